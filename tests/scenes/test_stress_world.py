"""The stress world: generator options (left/right clothing, body proportions, shading, orbiting
camera) and the benchmark harness (designs, chain scoring, a quick end-to-end run)."""
from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.camera import Camera
from keypose_flow.mocap import MARKER_NAMES
from keypose_flow.mocap.skeleton import Skeleton
from keypose_flow.render.zbuffer import render_primitives
from keypose_flow.scenes.camera_paths import ORBIT_RATE, camera_track
from keypose_flow.scenes.synth import SynthConfig, synthesize
from keypose_flow.scenes.synth_body import LEFT_PARTS, SYNTH_PARTS, scale_body_motion, synth_body

ROOT = Path(__file__).resolve().parents[2]


def _stress():
    spec = importlib.util.spec_from_file_location("stress_bench", ROOT / "benchmarks" / "stress.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["stress_bench"] = mod
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def stress():
    return _stress()


# ------------------------------------------------------------------------------------------ generator
def test_same_clothing_gives_left_and_right_the_same_texture():
    names = list(SYNTH_PARTS)
    for seed in range(5):
        b = synth_body(np.random.default_rng(seed))
        for left in LEFT_PARTS:
            right = "r" + left[1:]
            assert np.array_equal(b.texture[names.index(left)], b.texture[names.index(right)]), (seed, left)


def test_distinct_clothing_changes_only_the_left_limbs():
    names = list(SYNTH_PARTS)
    same = synth_body(np.random.default_rng(3), long_sleeves=True)
    dist = synth_body(np.random.default_rng(3), long_sleeves=True, lr_clothing="distinct")
    for p, name in enumerate(names):
        changed = not np.array_equal(same.texture[p], dist.texture[p])
        assert changed == (name in LEFT_PARTS), name
    assert np.array_equal(same.radii, dist.radii)
    with pytest.raises(ValueError, match="lr_clothing"):
        synth_body(np.random.default_rng(0), lr_clothing="odd")


def _chain_skeleton() -> Skeleton:
    names = ("root", "lhipjoint", "lfemur", "ltibia", "lowerback", "lhumerus", "lradius")
    parents = np.array([-1, 0, 1, 2, 0, 4, 5])
    off = np.array([[0, 0, 0], [0.1, 0, -0.05], [0, 0, -0.4], [0, 0, -0.4], [0, 0, 0.2], [0.2, 0, 0], [0.25, 0, 0]],
                   float)
    return Skeleton(names, parents, off)


def test_scale_body_motion_scales_each_bone_and_the_root_track():
    sk = _chain_skeleton()
    rng = np.random.default_rng(1)
    T = 6
    J = np.zeros((T, 7, 3))
    J[:, 0] = np.c_[np.linspace(1.0, 3.0, T), np.full(T, 2.0), np.full(T, 0.95)]
    for b in range(1, 7):   # random bone directions, the skeleton's lengths
        d = rng.normal(size=(T, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        J[:, b] = J[:, sk.parents[b]] + d * np.linalg.norm(sk.offsets[b])
    s, legs, arms = 1.1, 0.95, 1.05
    sk2, J2 = scale_body_motion(sk, J, s, legs, arms)
    for b in range(1, 7):
        L0 = np.linalg.norm(J[:, b] - J[:, sk.parents[b]], axis=1)
        L1 = np.linalg.norm(J2[:, b] - J2[:, sk.parents[b]], axis=1)
        f = s * (legs if sk.bone_names[b] in ("lhipjoint", "lfemur", "ltibia") else
                 arms if sk.bone_names[b] in ("lhumerus", "lradius") else 1.0)
        np.testing.assert_allclose(L1, f * L0, rtol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(sk2.offsets[b]), f * np.linalg.norm(sk.offsets[b]))
        # directions kept (rotations unchanged)
        np.testing.assert_allclose((J2[:, b] - J2[:, sk.parents[b]]) / L1[:, None],
                                   (J[:, b] - J[:, sk.parents[b]]) / L0[:, None], atol=1e-12)
    # the root's track starts where it did and scales with stature x legs
    np.testing.assert_allclose(J2[0, 0, :2], J[0, 0, :2])
    np.testing.assert_allclose(np.linalg.norm(J2[-1, 0, :2] - J2[0, 0, :2]),
                               s * legs * np.linalg.norm(J[-1, 0, :2] - J[0, 0, :2]))
    same_sk, same_J = scale_body_motion(sk, J)
    assert same_sk is sk and same_J is J
    with pytest.raises(ValueError, match="stature"):
        scale_body_motion(sk, J, stature=0.0)


def test_shading_parameters_change_the_person_brightness():
    body = synth_body(np.random.default_rng(2), girth=1.0)
    sk_J = np.zeros((31, 3))
    from keypose_flow.mocap.skeleton import CMU_BONES
    idx = {n: i for i, n in enumerate(CMU_BONES)}
    # a crude standing pose: every joint on a vertical line, legs apart
    for n, i in idx.items():
        side = 0.12 if n.startswith("l") else -0.12 if n.startswith("r") else 0.0
        z = 0.1 if any(k in n for k in ("foot", "toes", "tibia")) else 0.5 if "femur" in n else 1.3
        sk_J[i] = (0.0, side, z)
    sk_J[idx["head"]] = (0, 0, 1.7)
    sk_J[idx["upperneck"]] = (0, 0, 1.55)
    cam = Camera(np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]), *_look(np.array([5.0, 0, 1.0])), 320, 240)
    prims = body.primitives(sk_J, 0.0)
    dark = render_primitives(prims, cam, ambient=0.3, diffuse=0.4)
    bright = render_primitives(prims, cam, ambient=0.6, diffuse=0.9)
    m = dark.label > 0
    assert m.sum() > 200
    assert bright.color[m].mean() > dark.color[m].mean() * 1.3


def _look(eye):
    from keypose_flow.camera import look_at
    return look_at(eye, np.array([0.0, 0.0, 1.0]))


def test_orbit_camera_turns_around_the_walker_at_its_rate():
    from keypose_flow.scenes.signals import smooth
    T, fps = 150, 25.0
    target = np.c_[np.linspace(0, 9, T), np.zeros(T), np.full(T, 0.9)]
    sm = smooth(target[:, :2], fps * 0.8)          # the cameras follow the walker's smoothed track
    for rate in (None, -0.5):
        tr = camera_track(target, "orbit", azimuth=-np.pi / 2, fps=fps, orbit_rate=rate, distance=6.0)
        rel = tr.centers[:, :2] - sm
        ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        want = ORBIT_RATE if rate is None else rate
        np.testing.assert_allclose(np.diff(ang[40:-40]) * fps, want, atol=0.02)
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 6.0, atol=1e-9)
        assert abs(ang[0] - (-np.pi / 2)) < 0.02 and not tr.static
    follow = camera_track(target, "follow", azimuth=-np.pi / 2, fps=fps, distance=6.0)
    rel = follow.centers[:, :2] - sm
    assert np.ptp(np.arctan2(rel[40:-40, 1], rel[40:-40, 0])) < 0.02


def test_synth_config_validates_the_new_fields():
    for bad in ({"lr_clothing": "x"}, {"body_scale": 0.0}, {"leg_scale": -1.0}, {"girth": -0.1},
                {"ambient": -0.5}, {"camera": "spin"}):
        with pytest.raises(ValueError):
            SynthConfig(**bad).resolved()
    assert SynthConfig(camera="orbit").resolved().camera == "orbit"


def test_a_stress_scene_has_the_asked_size_and_proportions():
    base = dict(activity="walking", driver="model", n_frames=12, camera="orbit", seed=4, person_px=120.0)
    a = synthesize(SynthConfig(**base))
    b = synthesize(SynthConfig(**base, body_scale=1.1, leg_scale=1.05, girth=1.1, ambient=0.3, diffuse=0.5))
    ha = np.ptp(a.groundtruth["joints"][..., 2], axis=1).mean()
    hb = np.ptp(b.groundtruth["joints"][..., 2], axis=1).mean()
    assert 1.08 < hb / ha < 1.2
    # the camera's focal length keeps the person at person_px, so the taller person is as tall in pixels
    box_a, box_b = a.groundtruth["person_box"], b.groundtruth["person_box"]
    assert abs(np.median(box_b[:, 3] - box_b[:, 1]) / np.median(box_a[:, 3] - box_a[:, 1]) - 1) < 0.12


# ------------------------------------------------------------------------------------------- harness
FAKE_SPLITS = {"walking": {"train": ["07_01", "07_02", "07_05", "07_09", "07_10", "07_11", "16_15", "35_01"],
                           "test": ["07_03", "05_01"]},
               "golf": {"train": [f"64_0{i}" for i in range(1, 8)], "test": ["64_08", "64_09", "64_10"]}}


def test_walking_design_covers_the_grid(stress):
    d = stress.walking_design(FAKE_SPLITS, 48, seed=0)
    assert len(d) == 48 and len({s.name for s in d}) == 48
    assert {s.trial for s in d} == set(FAKE_SPLITS["walking"]["train"]) | set(FAKE_SPLITS["walking"]["test"])
    cells = {(s.camera, s.direction) for s in d}
    assert len(cells) == 16
    test = [s for s in d if s.split == "test"]
    assert len(test) == 32 and {s.trial for s in test} == {"07_03", "05_01"}
    # every cell holds both test trials
    for c in cells:
        assert {s.trial for s in test if (s.camera, s.direction) == c} == {"07_03", "05_01"}
    px = np.array([s.person_px for s in d])
    assert px.min() >= 60 and px.max() <= 250 and px.min() < 75 and px.max() > 200
    for s in d:
        assert (s.width > 320) == (s.person_px > stress.LARGE_PX)
        assert s.camera != "static" or s.path == "straight"
        base = {"side": 90, "3/4": 45, "toward": 0, "away": 180}[s.direction]
        assert abs(abs(s.azimuth_deg) - base) <= 10.01 if s.direction in ("toward", "away") else \
            abs(abs(s.azimuth_deg) - base) < 1e-9
    # seeded: same seed same design, another seed another
    assert [s.key() for s in stress.walking_design(FAKE_SPLITS, 48, seed=0)] == [s.key() for s in d]
    assert [s.key() for s in stress.walking_design(FAKE_SPLITS, 48, seed=1)] != [s.key() for s in d]
    # a longer design starts with the shorter one
    assert [s.key() for s in stress.walking_design(FAKE_SPLITS, 64, seed=0)[:48]] == [s.key() for s in d]


def test_golf_design_covers_the_grid(stress):
    d = stress.golf_design(FAKE_SPLITS, 24, seed=0)
    assert len(d) == 24
    assert {s.trial for s in d} == {f"64_{i:02d}" for i in range(1, 11)}
    te = [s for s in d if s.split == "test"]
    assert len(te) == 12 and all(sum(s.trial == t for s in te) == 4 for t in ("64_08", "64_09", "64_10"))
    for split in ("test", "train"):
        ss = [s for s in d if s.split == split]
        assert {s.direction for s in ss} == {"left", "right"}
        e = np.array([s.elevation_deg for s in ss])
        dist = np.array([s.distance for s in ss])
        assert e.min() >= 5 and e.max() <= 35 and e.min() < 10 and e.max() > 30
        assert dist.min() >= 4 and dist.max() <= 9
    for s in d:
        np.testing.assert_allclose(math.degrees(math.atan2(s.cam_height, s.distance)), s.elevation_deg, atol=0.05)
        assert (s.azimuth_deg > 0) == (s.direction == "left")


def test_gait_phase_tells_the_chain_from_its_mirror(stress):
    kf = np.array([10, 38, 65, 93])
    np.testing.assert_allclose(stress.gait_phase(kf + 1, kf), [1 / 28, 1 / 27, 1 / 28, 1 / 28])
    mirror = stress.gait_phase(np.array([24, 51, 79, 107]), kf)
    assert np.all(np.abs(mirror) > 0.4)
    assert np.isnan(stress.gait_phase(np.array([3]), np.zeros(0))).all()
    assert abs(abs(stress.gait_phase(np.array([20]), np.array([6]), cycle=28.0)[0]) - 0.5) < 1e-9


def _truth(T=100, cycle=28):
    t = np.arange(T)
    rng = np.random.default_rng(0)
    mk = rng.normal(scale=0.3, size=(T, 15, 3)) + np.c_[0.05 * t, np.zeros(T), np.full(T, 1.0)][:, None]
    names = list(MARKER_NAMES)
    mk[:, names.index("l_hip")] = mk[:, 0] + [0, 0.1, 0]
    mk[:, names.index("r_hip")] = mk[:, 0] - [0, 0.1, 0]
    root = mk[:, 0].copy()
    return {"markers": mk, "marker_names": np.array(names), "root_pos": root,
            "key_frames": np.arange(5, T, cycle), "key_names": np.array(["left_front"] * len(range(5, T, cycle))),
            "R": np.repeat(np.eye(3)[None], T, 0), "t": np.zeros((T, 3))}


def _swap_lr(markers):
    names = list(MARKER_NAMES)
    out = np.asarray(markers, float).copy()
    for i, n in enumerate(names):
        if n.startswith("l_"):
            j = names.index("r_" + n[2:])
            out[:, [i, j]] = out[:, [j, i]]
    return out


def test_score_scene_perfect_and_mirror(stress):
    tr = _truth()
    spec = stress.SceneSpec("x", "walking", "07_03", "test", "follow", "side", 90.0, 90.0, 320, 240)
    refine = {"markers": tr["markers"], "root_pos": tr["root_pos"], "valid": np.ones(100, bool)}
    from keypose_flow.evaluation import heading_from_markers
    f = tr["key_frames"] + 1
    hip = heading_from_markers(tr["markers"], tr["marker_names"])
    link = {"frame": f, "ground_xy": tr["root_pos"][f, :2], "heading": hip[f]}
    good = stress.score_scene(spec, tr, refine, link, [])
    assert good["chain_ok"] and not good["silent_mirror"] and good["cause"] == "ok"
    assert good["mpjpe_mm"] == 0 and good["root_dx_cm"] == 0 and good["coverage"] == 1
    assert good["track_err_m"] == 0 and good["track_heading_deg"] == 0
    lost = stress.score_scene(spec, tr, refine, dict(link, ground_xy=link["ground_xy"] + [0.0, 2.0]), [])
    assert lost["cause"] == "lost" and abs(lost["track_err_m"] - 2.0) < 1e-9
    # the camera (R = I, t = 0) sits at the origin and the walk goes along +x: an error along x is depth
    far = stress.score_scene(spec, tr, refine, dict(link, ground_xy=link["ground_xy"] + [2.0, 0.0]), [])
    assert far["cause"] == "lost:depth" and far["track_depth_m"] > 1.9
    flip = stress.score_scene(spec, tr, refine, dict(link, heading=link["heading"] + np.pi), [])
    assert flip["cause"] == "flip"
    # the chain is judged on the output poses: left and right swapped is the mirror, whatever the linker kept
    mirrored = dict(refine, markers=_swap_lr(tr["markers"]))
    bad = stress.score_scene(spec, tr, mirrored, link, [])
    assert not bad["chain_ok"] and bad["silent_mirror"] and bad["cause"] == "mirror"
    assert bad["legs_agree"] == 0.0 and bad["legs_frames"] > 10 and not bad["link_mirror"]
    warned = stress.score_scene(spec, tr, mirrored, link, ["left_right_ambiguous"])
    assert not warned["chain_ok"] and not warned["silent_mirror"] and warned["mirror"]
    # the linker kept the mirror chain, the refiner output the right legs: correct, the link's chain noted
    rescued = stress.score_scene(spec, tr, refine, {"frame": tr["key_frames"] + 14}, [])
    assert rescued["chain_ok"] and rescued["link_mirror"] and rescued["legs_agree"] == 1.0
    # frames without a pose hold the nearest pose; coverage follows valid
    m = tr["markers"].copy()
    m[:10] = np.nan
    part = stress.score_scene(spec, tr, {"markers": m, "root_pos": tr["root_pos"], "valid": np.arange(100) >= 10},
                              {"frame": tr["key_frames"]}, [])
    assert part["coverage"] == 0.9 and part["mpjpe_cov_mm"] == 0 and part["mpjpe_mm"] > 0
    failed = stress.score_scene(spec, tr, None, None, ["x"])
    assert failed["status"] == "failed"
    d = stress.distributions([dict(good, split="test"), dict(bad, split="test"), dict(failed, split="test")],
                             "walking")["test"]
    assert d["n"] == 3 and d["chain_correct"] == 1 and d["silent_mirrors"] == 1 and d["failed"] == 1
    assert np.isinf(d["mpjpe_mm"][2])   # a failure is the worst
    rows = [dict(r, split="test", camera="follow", direction="side", person_px=90.0) for r in (good, bad, failed)]
    text = stress.distribution_text(stress.distributions(rows, "walking"), "walking")
    assert "chain correct 1/3" in text and "silent mirrors 1" in text and "worst    fail" in text
    bd = {(a, b): st for a, b, st in stress.breakdown(rows, "walking")}
    assert bd[("camera", "follow")]["n"] == 3 and bd[("person px", "60-100")]["chain_correct"] == 1
    md = stress.breakdown_text(rows, "walking", markdown=True)
    assert md.splitlines()[0].startswith("| factor") and len(md.splitlines()) == 2 + len(bd)
    assert "| scene |" in stress.table(rows, "walking", markdown=True)


def test_golf_score_depth_along_the_line_of_sight(stress):
    tr = _truth()
    T = 100
    tr["root_pos"] = np.tile([0.0, 0.0, 1.0], (T, 1))
    # camera at (5, 0, 2) looking at the origin: depth is along x
    from keypose_flow.camera import look_at
    R, t = look_at(np.array([5.0, 0, 2.0]), np.zeros(3))
    tr["R"], tr["t"] = np.repeat(R[None], T, 0), np.repeat(t[None], T, 0)
    spec = stress.SceneSpec("g", "golf", "64_08", "test", "static", "left", 30.0, 90.0, 320, 240)
    pr = tr["root_pos"] + [0.1, 0.02, 0]
    out = stress.score_scene(spec, tr, {"markers": tr["markers"], "root_pos": pr, "valid": np.ones(T, bool)},
                             {"frame": np.array([5, 33, 61])}, [])
    assert abs(out["depth_cm"] - 10.0) < 1e-6 and abs(out["lateral_cm"] - 2.0) < 1e-6
    assert "frame_kinds" not in out and stress._cell(out, "kinds", "s") == "—"
    fk = np.zeros(T, np.int8)
    fk[:10], fk[90:] = 2, 3
    out = stress.score_scene(spec, tr, {"markers": tr["markers"], "root_pos": pr, "valid": np.ones(T, bool),
                                        "frame_kind": fk}, {"frame": np.array([5, 33, 61])}, [])
    assert out["frame_kinds"] == {"refined": 0.8, "interpolated": 0.0, "held": 0.1, "extrapolated": 0.1}
    assert stress._cell(out, "kinds", "s") == "0.80/0.00/0.10/0.10"


@pytest.mark.slow
def test_quick_run_end_to_end(stress, cmu_dir, tmp_path):
    """One short scene through the whole harness: rendered, run through walking.yaml without ground
    truth, scored; a second call reads the scores from the cache."""
    argv = ["--quick", "--only", "w05", "--cache", str(tmp_path), "--mocap", str(cmu_dir),
            "--json", str(tmp_path / "out.json")]
    assert stress.main(argv) == 0
    out = json.loads((tmp_path / "out.json").read_text())
    (row,) = out["rows"]
    assert row["status"] == "ok", row
    assert np.isfinite(row["mpjpe_mm"]) and 0 < row["coverage"] <= 1
    bundle = Path(row["scene_dir"]) / "bundle"
    assert not (bundle / "groundtruth.h5").exists()
    assert "extrinsics" not in (bundle / "camera.yaml").read_text()
    assert stress.main(argv) == 0
    again = json.loads((tmp_path / "out.json").read_text())["rows"][0]
    assert again["cached"] and again["mpjpe_mm"] == row["mpjpe_mm"]


def test_leg_order_agreement_tells_the_mirror_from_the_poses(stress):
    tr = _truth()
    names = list(MARKER_NAMES)
    gt = tr["markers"]
    a, n = stress.leg_order_agreement(gt, gt, names)
    assert a == 1.0 and n > 10
    a, n2 = stress.leg_order_agreement(_swap_lr(gt), gt, names)
    assert a == 0.0 and n2 == n
    # only mid-stride frames count: a larger separation threshold judges fewer frames
    assert stress.leg_order_agreement(gt, gt, names, min_sep=0.4)[1] < n
    # half the frames mirrored: half agree; frames marked invalid are not judged
    half = gt.copy()
    half[50:] = _swap_lr(gt)[50:]
    a, _ = stress.leg_order_agreement(half, gt, names)
    assert 0.3 < a < 0.7
    assert stress.leg_order_agreement(half, gt, names, valid=np.arange(100) < 50)[0] == 1.0
    assert np.isnan(stress.leg_order_agreement(gt, gt, names, valid=np.zeros(100, bool))[0])


def test_scene_folder_is_keyed_by_spec_and_version_only(stress, monkeypatch, tmp_path):
    spec = stress.SceneSpec("w99_x", "walking", "07_03", "test", "follow", "side", 90.0, 90.0, 320, 240)
    a = stress.scene_folder(spec, tmp_path)
    monkeypatch.setattr(stress, "generator_fingerprint", lambda: "something-else")
    assert stress.scene_folder(spec, tmp_path) == a          # other owners' files do not re-render
    monkeypatch.setattr(stress, "SCENE_VERSION", "next")
    assert stress.scene_folder(spec, tmp_path) != a
    other = stress.SceneSpec("w99_x", "walking", "07_03", "test", "follow", "side", 90.0, 120.0, 320, 240)
    assert stress.scene_folder(other, tmp_path) != a
    # a stored run of an older key scheme is found by its spec.json
    from dataclasses import asdict
    old = tmp_path / "w99_x-0123456789"
    old.mkdir()
    (old / "spec.json").write_text(json.dumps(asdict(spec), default=str))
    assert stress._find_scene_folder(spec, tmp_path, "abc") is None
    (old / "manifest-abc.json").write_text("{}")
    assert stress._find_scene_folder(spec, tmp_path, "abc") == old
    assert stress._find_scene_folder(other, tmp_path, "abc") is None


def _row(name, split, mp, **kw):
    return {"name": name, "split": split, "status": "ok", "mpjpe_mm": mp, "chain_ok": True, "cause": "ok", **kw}


def test_targets_walking_and_golf(stress):
    rows = [_row(f"w{i:02d}", "test", 50.0 + i) for i in range(20)]
    t = {a: ok for a, _, _, ok in stress.targets(stress.distributions(rows, "walking"), "walking")}
    assert all(t.values()), t
    rows[0] = dict(rows[0], chain_ok=False, mirror=True, silent_mirror=True, mpjpe_mm=250.0)
    t = {a: (b, ok) for a, b, _, ok in stress.targets(stress.distributions(rows, "walking"), "walking")}
    assert t["chain correct"] == ("19/20 (95 %)", True) and t["silent mirrors"] == ("1", False)
    assert not t["MPJPE worst mm"][1] and t["MPJPE median mm"][1]
    rows[1] = dict(rows[1], chain_ok=False)
    t = {a: ok for a, _, _, ok in stress.targets(stress.distributions(rows, "walking"), "walking")}
    assert not t["chain correct"]
    failed = rows + [{"name": "w99", "split": "test", "status": "failed", "cause": "failed"}]
    t = {a: (b, ok) for a, b, _, ok in stress.targets(stress.distributions(failed, "walking"), "walking")}
    assert t["MPJPE worst mm"] == ("fail", False)
    assert "NOT MET" in stress.targets_text(stress.distributions(rows, "walking"), "walking")
    assert stress.targets({"train": {}}, "walking") == []
    g = [_row("g0", "test", 70.0, coverage=1.0, depth_cm=4.0, elevation_deg=10.0),
         _row("g1", "test", 85.0, coverage=1.0, depth_cm=5.5, elevation_deg=30.0)]
    t = {a: (b, ok) for a, b, _, ok in stress.targets(stress.distributions(g, "golf"), "golf")}
    assert t["MPJPE all frames mean mm"] == ("77.5", True) and t["depth mean cm"] == ("4.8", True)
    assert t["coverage min"][1]
    g[1]["coverage"] = 0.6
    t = {a: ok for a, _, _, ok in stress.targets(stress.distributions(g, "golf"), "golf")}
    assert not t["coverage min"] and t["depth mean cm"]
    el = stress.elevation_table(g + [_row("g2", "train", 200.0, coverage=1.0, depth_cm=9.0, elevation_deg=12.0)])
    lines = el.splitlines()
    assert len(lines) == 4 and lines[1].split()[:3] == ["test", "5-15", "1"] and lines[3].split()[:2] == ["train", "5-15"]
    assert lines[2].split()[3] == "85.0"


def test_compare_and_auto_jobs(stress):
    now = [_row("w00", "test", 90.0, depth_cm=3.0), _row("w01", "test", 70.0)]
    then = [_row("w00", "test", 900.0, chain_ok=False, lost=True, cause="lost:depth", depth_cm=80.0)]
    text = stress.compare_text(now, then, "walking")
    lines = text.splitlines()
    assert len(lines) == 2 and "-810.0" in lines[1] and "lost:depth" in lines[1] and lines[1].split()[2:4] == ["lost", "ok"]
    assert stress.compare_text(now, then, "walking", markdown=True).count("\n") == 2
    assert stress.auto_jobs(0.1, 2) == 2 and stress.auto_jobs(1.0, 2) == 1 and stress.auto_jobs(9.0, 2) == 1
    assert stress.auto_jobs(0.0, 8) == 8 and stress.auto_jobs(3.4, 8) == 5


@pytest.mark.slow
def test_render_only_renders_once_and_runs_nothing(stress, cmu_dir, tmp_path, capsys):
    argv = ["--quick", "--only", "w05", "--cache", str(tmp_path), "--mocap", str(cmu_dir), "--render-only"]
    assert stress.main(argv) == 0
    (folder,) = (tmp_path / "stress" / "scenes").iterdir()
    assert (folder / "done").is_file() and (folder / "bundle" / "camera.yaml").is_file()
    assert (folder / "generator.txt").read_text().strip() == stress.generator_fingerprint()
    assert not list(folder.glob("manifest-*")) and not (tmp_path / "stress" / "results").exists()
    stamp = (folder / "done").stat().st_mtime_ns
    assert stress.main(argv) == 0
    assert (folder / "done").stat().st_mtime_ns == stamp       # found, not rendered again
    assert "1 scenes rendered or found" in capsys.readouterr().out


def test_poses_stage_follows_the_pipeline(stress, tmp_path):
    assert stress.poses_stage(stress.PIPELINES["walking"]) == "refine"
    assert stress.poses_stage(stress.PIPELINES["golf"]) == "refine"
    # a stage added after the refiner that the evaluation (and the exports) read: it is what is scored
    (tmp_path / "p.yaml").write_text(
        "name: p\nstages:\n  scene:\n    uses: source/synthetic\n  refine:\n    uses: refiner/nelder_mead\n"
        "  place:\n    uses: placement/ground_contact\n    inputs: {poses: refine}\n"
        "  evaluate:\n    uses: evaluate/groundtruth\n    inputs: {scene: scene, poses: place.poses}\n")
    assert stress.poses_stage(tmp_path / "p.yaml") == "place"
    (tmp_path / "t.yaml").write_text(
        "name: t\nstages:\n  refine:\n    uses: refiner/nelder_mead\n"
        "  table:\n    uses: export/table\n    inputs: {poses: refine2}\n")
    assert stress.poses_stage(tmp_path / "t.yaml") == "refine2"
    (tmp_path / "q.yaml").write_text("name: q\nstages:\n  a:\n    uses: source/synthetic\n")
    assert stress.poses_stage(tmp_path / "q.yaml") == "refine"


def test_run_pipeline_runs_one_stage_at_a_time_by_default(stress, monkeypatch, tmp_path):
    seen = []

    class Done:
        returncode, stdout, stderr = 0, "ok", ""

    def fake_run(args, **kw):
        seen.append((args, kw["env"]))
        return Done()

    monkeypatch.setattr(stress.subprocess, "run", fake_run)
    stress.run_pipeline(Path("p.yaml"), tmp_path / "b", tmp_path, tmp_path / "m.json", "place")
    stress.run_pipeline(Path("p.yaml"), tmp_path / "b", tmp_path, tmp_path / "m.json", stage_jobs=2)
    (a1, e1), (a2, e2) = seen
    assert e1["KEYPOSE_FLOW_JOBS"] == "1" and e2["KEYPOSE_FLOW_JOBS"] == "2"
    assert e1["KEYPOSE_FLOW_FRAME_JOBS"] == "1" and e2["KEYPOSE_FLOW_FRAME_JOBS"] == "2"
    assert a1[a1.index("--until") + 1] == "place" and a2[a2.index("--until") + 1] == "refine"
    assert "scene.groundtruth=false" in a1 and "scene=source/video" in a1


def test_chain_choice_is_read_from_the_refine_record(stress):
    msg = ("chains refined the 'mirror' chain: margin 0.482 nats per frame over 'kept' (screened image "
           "evidence per frame on frames 3..90, lower is better: kept -0.166, mirror -0.647, shifted -0.409)")
    man = {"stages": {"link": {"diagnostics": []}, "refine": {"diagnostics": [{"code": "chains", "message": msg}]}}}
    assert stress.chain_choice(man) == {"chain_choice": "mirror", "chain_margin": 0.482}
    assert stress.chain_choice({"stages": {"refine": {"diagnostics": [{"code": "x", "message": msg}]}}}) == {}
    r = {"status": "ok", "chain_ok": True, "chain_phase": 0.45, "legs_agree": 1.0, "chain_choice": "mirror",
         "chain_margin": 0.482, "warnings": ["chains", "left_right_ambiguous"]}
    assert stress._cell(r, "chain", "s") == "ok legs 1.00 link 0.45 chose mirror 0.48"
    assert stress._cell(r, "warn", "s") == "left_right_ambiguous"


def test_registration_check_takes_the_resize_factor_from_the_scene_artefact(stress, tmp_path):
    """golf.yaml has no ``persons`` stage: the resize factor of ``source/video`` must come from the scene
    artefact, else a resized static golf scene's exact homographies read as metres off (``registration``)."""
    from keypose_flow.engine.h5store import write_artefact

    s = 0.6
    scene_h5, per_h5 = tmp_path / "scene.h5", tmp_path / "persons.h5"
    write_artefact(str(scene_h5), {"scale": s, "width": 192, "frames": np.zeros((2, 4, 4), np.uint8)}, {})
    write_artefact(str(per_h5), {"scale": 0.9}, {})
    golf = {"stages": {"scene": {"status": "ran", "artefacts": {"scene": str(scene_h5)}}}}
    walk = {"stages": {"scene": {"status": "hit", "artefacts": {"scene": str(scene_h5)}},
                       "persons": {"status": "ran", "artefacts": {"persons": str(per_h5)}}}}
    assert stress.resize_factor(golf) == s
    assert stress.resize_factor(walk) == s          # the scene's own factor wins over a stage's copy
    old = {"stages": {"persons": {"status": "ran", "artefacts": {"persons": str(per_h5)}}}}
    assert stress.resize_factor(old) == 0.9         # older manifests: the persons stage's
    assert stress.resize_factor({"stages": {}}) == 1.0
    # the registration error at the person with the resized truth: 0 with the factor, metres without it
    tr = _truth()
    tr["H_ground"] = np.tile(np.array([[200.0, 0, 160], [0, -20.0, 200], [0, 0.1, 1]]), (100, 1, 1))
    S = np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])
    reg = {"H_ground": S @ tr["H_ground"]}
    spec = stress.SceneSpec("g", "golf", "64_08", "test", "static", "left", 90.0, 90.0, 320, 240)
    refine = {"markers": tr["markers"], "root_pos": tr["root_pos"], "valid": np.ones(100, bool)}
    right = stress.score_scene(spec, tr, refine, None, [], reg, stress.resize_factor(golf))
    assert right["registration_err_m"] < 1e-9 and right["cause"] != "registration"
    wrong = stress.score_scene(spec, tr, refine, None, [], reg, 1.0)
    assert wrong["registration_err_m"] > 0.3 and wrong["cause"] == "registration"
