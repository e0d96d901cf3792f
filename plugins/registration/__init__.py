"""Ground-plane registration stages: ``registration/static`` and ``registration/homography_chain``."""
