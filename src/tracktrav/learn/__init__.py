"""learn layer (being written)."""
