"""Template-bank builders (``templates/*``)."""
