"""The package's version: a leaf module, so that any module can read it without importing up."""

__version__ = "0.1.0"
