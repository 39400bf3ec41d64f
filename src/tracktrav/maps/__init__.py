"""maps layer (being written)."""
