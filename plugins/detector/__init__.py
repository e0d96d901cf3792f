"""Key-pose detectors (``detector/*``): hypotheses of (frame, position, scale, view, key, α)."""
