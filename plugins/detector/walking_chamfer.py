"""``detector/walking_chamfer``: the walking key-pose detector (one key posture per gait cycle, the
left leg in front), templates rendered from the walking motion model in the same stage."""
from __future__ import annotations

from keypose_flow_plugins.detector._activity import ActivityChamfer


class WalkingChamfer(ActivityChamfer):
    """Left-front key postures of a walker."""

    kind, name, version = "detector", "walking_chamfer", "1"
    activity = "walking"
