"""levee_inspect.models"""
