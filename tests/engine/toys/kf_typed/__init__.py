"""Toy stages whose ports declare artefact views (``keypose_flow.engine.stage.Port``), for the
``resolve`` view checks; loaded through ``plugin_paths`` (never installed)."""
