"""The one command on the two real clips of ../shared/videos, checked against hand-marked person boxes
(tests/data/marks/*.yaml): the projected pelvis lies inside the marked box on >= 90 % of the marked
frames where the person is visible, and every marked frame where she is hidden is flagged (no valid
pose there, or inside a ``weak_image_support`` / ``person_hidden`` run).

The runs use the default cache (``$KEYPOSE_FLOW_CACHE`` or ./cache), so a second run is all hits."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from keypose_flow.engine.runner import run_pipeline

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("KEYPOSE_FLOW_SHARED") or ROOT.parent / "shared")
MARKS = ROOT / "tests" / "data" / "marks"

pytestmark = [pytest.mark.shared, pytest.mark.slow]


def load_marks(clip: str) -> list[dict]:
    doc = yaml.safe_load((MARKS / f"{clip}.yaml").read_text())
    return [{"frame": int(m["frame"]), "box": np.asarray(m.get("box", [np.nan] * 4), float),
             "visible": bool(m.get("visible", True))} for m in doc["frames"]]


def flagged_frames(res, T: int) -> np.ndarray:
    """Frames a user is told about: not valid after the checks, or inside a run of a diagnostic that
    names frames where the pose does not rest on the person."""
    valid = np.asarray(res.artefact("check")["valid"], bool)
    flag = ~valid
    for _, d in res.diagnostics():
        if d.get("code") in ("weak_image_support", "person_hidden"):
            runs = d.get("details", {}).get("frames") or d.get("details", {}).get("runs") or []
            for a, b in runs:
                flag[int(a):int(b) + 1] = True
    return flag


def run_clip(clip: str, activity: str, tmp_path: Path):
    video = SHARED / "videos" / f"{clip}.mp4"
    if not video.is_file():
        pytest.skip(f"needs {video} (../shared/videos); not present here")
    res = run_pipeline(str(ROOT / "pipelines" / f"{activity}_video.yaml"),
                       sets=[f"scene.video={video}", f"out.path={tmp_path / clip}"])
    assert res.ok, f"{res.failed}: {res.records[res.failed].error}" if res.failed else ""
    return res


def pelvis_in_box_rate(res, marks: list[dict]) -> tuple[float, list]:
    uv = np.asarray(res.artefact("poses_2d")["uv"], float)[:, 0]       # pelvis, original px
    valid = np.asarray(res.artefact("check")["valid"], bool)
    rows = []
    for m in marks:
        if not m["visible"]:
            continue
        t, b = m["frame"], m["box"]
        u, v = uv[t]
        inside = bool(valid[t] and b[0] <= u <= b[2] and b[1] <= v <= b[3])
        rows.append((t, inside, round(float(u), 1), round(float(v), 1)))
    return float(np.mean([r[1] for r in rows])), rows


@pytest.mark.parametrize("clip,activity", [("walking_park", "walking"), ("golfdb_swing", "golf")])
def test_pelvis_inside_the_marked_boxes(clip, activity, tmp_path):
    res = run_clip(clip, activity, tmp_path)
    marks = load_marks(clip)
    assert sum(m["visible"] for m in marks) >= 9 and len(marks) >= 10
    rate, rows = pelvis_in_box_rate(res, marks)
    assert rate >= 0.9, f"pelvis inside the marked box on {rate:.0%} of the visible marked frames: {rows}"
    flag = flagged_frames(res, len(res.artefact("check")["valid"]))
    hidden = [m["frame"] for m in marks if not m["visible"]]
    assert all(flag[t] for t in hidden), f"hidden frames not flagged: {[t for t in hidden if not flag[t]]}"
    out = tmp_path / clip
    for f in ("overlay.mp4", "contact_sheet.png", "trajectory.png", "poses.csv", "poses_2d.csv", "poses.bvh"):
        assert (out / f).is_file() and (out / f).stat().st_size > 100, f
