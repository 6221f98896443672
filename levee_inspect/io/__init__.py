"""levee_inspect.io"""
