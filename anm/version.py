"""The version of anm (one place: the package, the files it writes)."""

__version__ = "0.1.0"
