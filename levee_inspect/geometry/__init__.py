"""levee_inspect.geometry"""
