"""levee_inspect.synth"""
