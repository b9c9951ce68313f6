"""stlctl: learn safe robot controllers from Signal Temporal Logic specifications."""

__version__ = "0.1.0"
