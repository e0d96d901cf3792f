"""Person tracks (``persons/*``): the target person's box in every frame."""
