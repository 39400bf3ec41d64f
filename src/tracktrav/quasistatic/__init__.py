"""quasistatic layer (being written)."""
