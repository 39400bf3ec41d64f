"""physics layer (being written)."""
