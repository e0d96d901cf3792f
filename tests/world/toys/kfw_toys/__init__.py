"""Toy stages for the batch tests (loaded through a pipeline's ``plugin_paths``)."""
