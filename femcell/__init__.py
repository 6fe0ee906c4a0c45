"""femcell: finite-element solver for soft-walled Hele-Shaw cells."""

__version__ = "0.1.0"
__all__ = ["__version__"]
