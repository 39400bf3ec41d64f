"""Pictures: renders of a state, maps, plots. The only layer that imports matplotlib."""
