"""Renderers of the body model: fast part-label maps (``parts``) and, for synthetic scenes, a
z-buffered textured renderer."""
