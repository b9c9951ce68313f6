"""The public Python API layer (what ``import stlctl`` re-exports and what the CLI calls)."""
