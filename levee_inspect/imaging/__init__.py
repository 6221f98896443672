"""levee_inspect.imaging"""
