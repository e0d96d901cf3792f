"""#16 item 4: the user-facing walking pipelines search front and back views too (walks towards and
away from the camera), not only the paper's six side and three-quarter views."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from keypose_flow.detect.templates import VIEW_SETS

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("pipeline", ["walking.yaml", "walking_video.yaml"])
def test_default_walking_banks_have_front_and_back_views(pipeline):
    doc = yaml.safe_load((ROOT / "pipelines" / pipeline).read_text())
    tpl = doc["stages"]["templates"]
    assert tpl["uses"] == "templates/spatiotemporal"
    views = tpl.get("params", {}).get("views", "activity")
    assert views == "eight", f"{pipeline}: templates.views is {views!r}"
    azimuths = set(VIEW_SETS[views])
    assert {0.0, 180.0} <= azimuths and {90.0, -90.0} <= azimuths
