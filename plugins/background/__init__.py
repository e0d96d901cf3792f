"""background stages."""
