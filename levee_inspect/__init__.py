"""levee_inspect: offline UAV levee-inspection pipeline."""
__version__ = "0.1.0"
