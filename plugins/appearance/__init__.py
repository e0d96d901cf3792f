"""appearance stages."""
