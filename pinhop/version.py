"""The package version (a leaf module: anything may import it without an upward arrow)."""

__version__ = "0.1.0"
