"""placement stages."""
