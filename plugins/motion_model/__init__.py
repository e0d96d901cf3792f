"""Motion-model builders (``motion_model/*``)."""
