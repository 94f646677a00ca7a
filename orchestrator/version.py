"""The package version (a leaf: studies key their runs with it)."""
__version__ = "0.1.0"
