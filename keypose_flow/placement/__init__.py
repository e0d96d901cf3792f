"""Where the body stands: the person's size and the depth from where the feet touch the ground
(:mod:`keypose_flow.placement.contact`)."""
from .contact import (PlacementSettings, PlacementResult, difference, foreground_mask, frame_extremes, lowest_point,
                      measure_extremes, place_poses, solve_frame)

__all__ = ["PlacementSettings", "PlacementResult", "difference", "foreground_mask", "frame_extremes", "measure_extremes",
           "place_poses", "solve_frame", "lowest_point"]
