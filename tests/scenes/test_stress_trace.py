"""benchmarks/stress.py's stage trace: where along persons -> detect -> filter -> link -> ground -> chain ->
placement -> refine a scene goes wrong, from the truth in the image (so that a lost track is told apart
from detections on the person whose ground point is off)."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
T = 40
H_PX = 80.0          # the person's true height in the image, original pixels
SCALE = 0.5          # source/video's resize: scene px / original px


@pytest.fixture(scope="module")
def stress():
    spec = importlib.util.spec_from_file_location("stress_bench_trace", ROOT / "benchmarks" / "stress.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["stress_bench_trace"] = mod
    spec.loader.exec_module(mod)
    return mod


def _truth():
    """A walker along x at y = 0, seen by a camera at (0, -10, 2) (R = I); the ground maps to the image
    by u = 160 + 20 x, v = 200 - 10 y, so the point under her root is at (160 + 20 x, 200)."""
    x = np.linspace(-1.0, 1.0, T)
    root = np.stack([x, np.zeros(T), np.full(T, 0.9)], axis=1)
    H = np.array([[20.0, 0.0, 160.0], [0.0, -10.0, 200.0], [0.0, 0.0, 1.0]])
    u = 160 + 20 * x
    box = np.stack([u - 15, np.full(T, 200 - H_PX), u + 15, np.full(T, 200.0)], axis=1).astype(int)
    box[-2:] = 0          # not seen in the last two frames
    return {"root_pos": root, "H_ground": np.repeat(H[None], T, axis=0), "person_box": box,
            "R": np.repeat(np.eye(3)[None], T, axis=0), "t": np.repeat(np.array([[0.0, 10.0, -2.0]]), T, axis=0)}


def _hyp(u_orig, v_orig, frames, h_orig=H_PX):
    """Hypotheses with ground anchors given in original pixels (stored in scene pixels, as the detector)."""
    u = np.asarray(u_orig, float)
    v = np.asarray(v_orig, float)
    return {"frame": np.asarray(frames, int), "u": (u + 0.5) * SCALE - 0.5, "v": (v + 0.5) * SCALE - 0.5,
            "height_px": np.full(len(u), h_orig * SCALE)}


def _on_her(truth, frames, dv=0.0, du=0.0, h=H_PX):
    f = np.asarray(frames)
    u = 160 + 20 * truth["root_pos"][f, 0] + du * H_PX
    return _hyp(u, np.full(len(f), 200.0 + dv * H_PX), f, h)


def _link(hyp_idx, frames, xy):
    return {"hypothesis": np.asarray(hyp_idx), "frame": np.asarray(frames), "ground_xy": np.asarray(xy, float)}


def _persons(truth, off_frames=()):
    b = truth["person_box"].astype(float).copy()
    b[list(off_frames)] += np.array([120.0, 0.0, 120.0, 0.0])     # the box on somebody else
    return {"boxes": b}


def test_all_on_her_nothing_enters(stress):
    tr = _truth()
    fr = np.arange(T - 2)
    hyp = _on_her(tr, fr)
    keys = np.array([3, 15, 30])
    out = stress.stage_trace(tr, SCALE, persons=_persons(tr), detect=hyp, on_track=hyp,
                             link=_link(keys, fr[keys], tr["root_pos"][fr[keys], :2]))
    assert out["persons_on"] == pytest.approx(1.0) and out["detect_on"] == pytest.approx(1.0)
    assert out["filter_on"] == pytest.approx(1.0) and out["link_on"] == pytest.approx(1.0)
    assert abs(out["anchor_dv"]) < 0.02 and abs(out["anchor_dh"]) < 0.02 and out["track_on_err_m"] < 1e-9
    r = {"status": "ok", "track_err_m": 0.0, "mpjpe_mm": 60.0, "depth_cm": 3.0, **out}
    assert stress.error_enters(r, "walking") == "-"
    assert stress.trace_cell(r).startswith("1.00/1.00/1.00/1.00 dv ")


def test_retained_detections_off_her_blame_the_stage_that_lost_her(stress):
    tr = _truth()
    fr = np.arange(T - 2)
    on = _on_her(tr, fr)
    far = _on_her(tr, fr, du=1.5)                     # somebody 1.5 heights to the right
    both = {k: np.concatenate([on[k], far[k]]) for k in on}
    keys = np.array([5, 20, 33])
    off_idx = len(fr) + keys                          # the linker took the far ones
    link = _link(off_idx, fr[keys], tr["root_pos"][fr[keys], :2] + [3.0, 0.0])
    # the filter still had her: the linker's choice
    out = stress.stage_trace(tr, SCALE, persons=_persons(tr), detect=both, on_track=both, link=link)
    assert out["link_on"] == 0.0 and out["link_off"] == 3
    r = {"status": "ok", "track_err_m": 3.0, **out}
    assert stress.error_enters(r, "walking") == "link"
    # the filter kept only the far ones, the detector had her, the person box on her: the filter
    only_far = {k: v[len(fr):] for k, v in both.items()}
    link2 = _link(keys, fr[keys], link["ground_xy"])
    out = stress.stage_trace(tr, SCALE, persons=_persons(tr), detect=both, on_track=only_far, link=link2)
    assert out["detect_on"] == pytest.approx(1.0) and out["filter_on"] == 0.0
    assert stress.error_enters({"status": "ok", "track_err_m": 3.0, **out}, "walking") == "filter"
    # ... and with the person box off her at those frames: the person track
    out = stress.stage_trace(tr, SCALE, persons=_persons(tr, off_frames=fr[keys]), detect=both,
                             on_track=only_far, link=link2)
    assert out["persons_on"] == pytest.approx(1 - 3 / (T - 2))
    assert stress.error_enters({"status": "ok", "track_err_m": 3.0, **out}, "walking") == "persons"
    # no hypothesis on her anywhere (golf: no person track, no filter): the detector
    out = stress.stage_trace(tr, SCALE, detect=only_far, link=link2)
    assert "persons_on" not in out and "filter_on" not in out and out["detect_on"] == 0.0
    assert stress.error_enters({"status": "ok", "track_err_m": 3.0, **out}, "golf") == "detect"


def test_on_her_in_the_image_but_the_ground_point_off_is_the_anchor(stress):
    tr = _truth()
    fr = np.arange(T - 2)
    hyp = _on_her(tr, fr, dv=-0.15, h=1.2 * H_PX)     # anchors 15 % of her height above, templates too big
    keys = np.array([4, 18, 31])
    xy = tr["root_pos"][fr[keys], :2] + [0.0, 1.1]     # placed 1.1 m too far
    out = stress.stage_trace(tr, SCALE, persons=_persons(tr), detect=hyp, on_track=hyp, link=_link(keys, fr[keys], xy))
    assert out["link_on"] == pytest.approx(1.0)
    assert out["anchor_dv"] == pytest.approx(-0.15, abs=0.01) and out["anchor_dh"] == pytest.approx(0.2, abs=0.01)
    assert out["track_on_err_m"] == pytest.approx(1.1)
    r = {"status": "ok", "track_err_m": 1.1, "lost": True, **out}
    assert stress.error_enters(r, "walking") == "anchor"
    # registration off first: that is named instead
    assert stress.error_enters({**r, "registration_err_m": 0.5}, "walking") == "registration"


def test_depth_after_placement_tells_place_from_refine(stress):
    tr = _truth()
    root = tr["root_pos"].copy()
    place = {"root_pos": root + [0.0, 0.3, 0.0]}     # 30 cm along the line of sight (the camera looks along +y)
    init = {"root_pos": root + [0.0, -0.5, 0.0]}
    out = stress.stage_trace(tr, SCALE, init=init, place=place)
    assert out["place_depth_cm"] == pytest.approx(30.0, abs=1.0) and out["init_depth_cm"] == pytest.approx(50.0, abs=2.0)
    r = {"status": "ok", "depth_cm": 28.0, "mpjpe_mm": 300.0, **out}
    assert stress.error_enters(r, "walking") == "place"
    good = stress.stage_trace(tr, SCALE, place={"root_pos": root + [0.0, 0.05, 0.0]})
    assert stress.error_enters({"status": "ok", "depth_cm": 28.0, **good}, "walking") == "refine"
    assert stress.error_enters({"status": "ok", "depth_cm": 28.0, "init_depth_cm": 40.0}, "golf") == "init"
    assert stress.error_enters({"status": "ok", "mirror": True, **good}, "walking") == "chain"
    assert stress.error_enters({"status": "failed", "failed_stage": "detect"}, "walking") == "failed:detect"


def test_trace_of_a_manifest_without_stages_is_empty(stress):
    assert stress.trace_manifest({"stages": {}}, _truth(), 1.0) == {}
    assert stress.stage_trace({"person_box": np.zeros((T, 4)), "root_pos": np.zeros((T, 3))}) == {}


def test_distributions_count_where_the_errors_enter(stress):
    rows = [{"name": f"w{i:02d}", "split": "test", "status": "ok", "mpjpe_mm": 100.0, "chain_ok": True,
             "cause": "ok", "enters": e} for i, e in enumerate(["anchor", "anchor", "place", "-"])]
    dist = stress.distributions(rows, "walking")
    assert dist["test"]["enters"] == {"anchor": 2, "place": 1, "-": 1}
    assert "enters anchor 2, place 1, - 1" in stress.distribution_text(dist, "walking")
    old = [{k: v for k, v in r.items() if k != "enters"} for r in rows]    # a run of an older harness
    assert "enters" not in stress.distributions(old, "walking")["test"]


def test_lateral_error_after_placement(stress):
    tr = _truth()
    root = tr["root_pos"].copy()
    out = stress.stage_trace(tr, SCALE, place={"root_pos": root + [0.4, 0.0, 0.0]})   # 40 cm across
    assert out["place_lateral_cm"] == pytest.approx(40.0, abs=2.0) and out["place_depth_cm"] < 5.0
    assert stress.error_enters({"status": "ok", "lateral_cm": 38.0, **out}, "walking") == "place"
    ok = stress.stage_trace(tr, SCALE, place={"root_pos": root})
    assert stress.error_enters({"status": "ok", "lateral_cm": 38.0, **ok}, "walking") == "refine"
