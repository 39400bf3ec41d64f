"""costs layer (being written)."""
