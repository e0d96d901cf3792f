"""Checks of recovered poses (``check/*``): named warnings in absolute terms."""
