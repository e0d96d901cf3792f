"""Toy stages for the engine tests, loaded through ``plugin_paths`` (never installed)."""
