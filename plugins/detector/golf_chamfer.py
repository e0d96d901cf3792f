"""``detector/golf_chamfer``: the golf key-pose detector (address, top of the backswing, finish),
templates rendered from the golf motion model in the same stage.

Its views default to all eight: a golfer is filmed face-on (φ = ±180°) or down the line (±90°), and
unlike a walker's, a golfer's front view is the most telling one (arms and club away from the body).
"""
from __future__ import annotations

from keypose_flow_plugins.detector._activity import ActivityChamfer


class GolfChamfer(ActivityChamfer):
    """Address, top and finish of a golf swing."""

    kind, name, version = "detector", "golf_chamfer", "1"
    activity = "golf"
