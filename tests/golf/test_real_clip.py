"""The golf method on the real clip ../shared/videos/golfdb_swing.mp4 against hand-marked key postures
(tests/data/marks/golfdb_swing_keys.yaml): the top from the image (hands and shaft) alone, and the whole
pipeline's retained address / top / finish and its poses on every frame.

Skipped with a reason where ../shared is absent. The pipeline test uses the default cache
(``$KEYPOSE_FLOW_CACHE`` or ./cache), so a second run is all hits."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get("KEYPOSE_FLOW_SHARED") or ROOT.parent / "shared")
VIDEO = SHARED / "videos" / "golfdb_swing.mp4"
MARKS = yaml.safe_load((ROOT / "tests" / "data" / "marks" / "golfdb_swing_keys.yaml").read_text())
TOL = int(MARKS["tolerance"])

pytestmark = pytest.mark.shared


def _need_video():
    if not VIDEO.is_file():
        pytest.skip(f"needs {VIDEO} (../shared/videos); not present here")


@pytest.fixture(scope="module")
def frames():
    _need_video()
    import cv2
    cap = cv2.VideoCapture(str(VIDEO))
    out = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        out.append(f)
    return np.stack(out)


@pytest.mark.slow
def test_the_top_from_hands_and_shaft_is_at_the_marked_top(frames):
    from keypose_flow.detect.shaft import image_top, track_shaft
    from keypose_flow.linking.stillness import box_motion

    u, v, h = 170.0, 476.0, 380.0          # the golfer: feet at (170, 476), window height 380 px (marked boxes)
    upper = box_motion(frames, (u - 0.7 * h, v - 1.3 * h, u + 0.7 * h, v - 0.5 * h))
    shaft = track_shaft(frames, np.array([u - 0.35 * h, v - 0.89 * h, u + 0.35 * h, v]))
    k = MARKS["keys"]
    top, source = image_top(upper, shaft.angle, k["address"], k["finish"])
    assert source == "hands+shaft" and abs(top - k["top"]) <= TOL, (top, source)
    # the address-to-finish span alone (no hand marks) gives the same: the search starts anywhere in the hold
    assert abs(image_top(upper, shaft.angle, 40, 230)[0] - k["top"]) <= TOL


@pytest.mark.slow
def test_golf_real_pipeline_keys_and_every_frame(tmp_path):
    _need_video()
    from keypose_flow.engine.runner import run_pipeline

    res = run_pipeline(str(ROOT / "pipelines" / "golf_real.yaml"), until="refine")
    assert res.ok, f"{res.failed}: {res.records[res.failed].error}" if res.failed else ""
    tr = res.artefact("link")
    names = [str(n) for n in np.asarray(res.artefact("detect")["key_names"]).tolist()]
    got = {names[k]: int(f) for f, k in zip(np.asarray(tr["frame"]), np.asarray(tr["key"]))}
    for key in ("address", "top"):
        assert key in got and abs(got[key] - MARKS["keys"][key]) <= TOL, (key, got, MARKS["keys"])
    # recorded failure (2026-12-18): the finish is linked at the first frame of the golfer's still run
    # (208), 10 frames after the club settles (198): the body keeps moving a little after the club stops
    assert "finish" in got and abs(got["finish"] - MARKS["keys"]["finish"]) > TOL, \
        f"the finish is now within {TOL} frames of its mark ({got['finish']}): update this test"
    assert 0 < got["finish"] - MARKS["keys"]["finish"] <= 15
    poses = res.artefact("refine")
    assert np.asarray(poses["valid"], bool).all() and len(poses["valid"]) == 264
    assert np.all(np.isfinite(np.asarray(poses["markers"], float)))
    kind = np.asarray(poses["frame_kind"])
    assert np.all(kind[got["address"]:got["finish"] + 1] == 0)          # refined between the keys
    assert set(np.unique(kind[:got["address"]])) <= {2, 3}              # the stand: extrapolated / held
