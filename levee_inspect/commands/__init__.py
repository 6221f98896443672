"""levee_inspect.commands"""
