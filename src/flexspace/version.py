"""The package version (written into every result file)."""

__version__ = "0.1.0"
