"""levee_inspect.stages"""
