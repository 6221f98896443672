"""levee_inspect.training"""
