"""Linkers on synthetic detection sets: 30 % false positives, one in three true key postures missing."""
import numpy as np
import pytest

from keypose_flow.linking import (GolfParams, Track, ViterbiParams, golf_trajectory, ground_positions,
                                  interpolate_trajectory, link_golf, link_greedy, link_viterbi,
                                  world_headings)
from keypose_flow.linking.synthetic import score_track, synthetic_detections


def _prepare(ds):
    h = ds.hypotheses
    xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
    return h, xy, world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)


@pytest.fixture(scope="module")
def scores():
    out = {"viterbi": [], "greedy": []}
    for seed in range(15):            # defaults were tuned on seeds 100-139: these are held out
        for kind in ("straight", "circle"):
            ds = synthetic_detections(kind, rng=seed)
            h, xy, hd = _prepare(ds)
            for name, fn in (("viterbi", link_viterbi), ("greedy", link_greedy)):
                out[name].append(score_track(fn(h, xy, hd, ds.fps), ds.key_frames, ds.key_heading, ds.detected))
    return out


def _mean(rows, k):
    return float(np.mean([r[k] for r in rows]))


def test_viterbi_precision_recall_heading(scores):
    v = scores["viterbi"]
    assert _mean(v, "precision") >= 0.95
    assert _mean(v, "recall_detected") >= 0.95
    assert _mean(v, "heading_ok") >= 0.95


def test_viterbi_beats_greedy_on_precision(scores):
    assert _mean(scores["viterbi"], "precision") > _mean(scores["greedy"], "precision") + 0.05


def test_false_positives_rejected_and_contract():
    ds = synthetic_detections("circle", rng=1)
    h, xy, hd = _prepare(ds)
    tr = link_viterbi(h, xy, hd, ds.fps)
    art = tr.to_artefact()
    N = len(h["frame"])
    assert art["rejected"].shape == (N,) and art["rejected"].sum() == N - len(art["frame"])
    assert np.all(np.diff(art["frame"]) > 0)
    assert art["alpha"].shape == (len(art["frame"]), 5) and art["ground_xy"].shape == (len(art["frame"]), 2)
    np.testing.assert_array_equal(art["traj_frame"], np.arange(art["frame"][0], art["frame"][-1] + 1))
    # the trajectory passes through the retained detections
    np.testing.assert_allclose(art["traj_xy"][art["frame"] - art["frame"][0]], art["ground_xy"], atol=1e-9)
    fps_retained = ds.truth[art["hypothesis"]]
    assert np.sum(fps_retained < 0) <= 1


def test_fps_scaling_same_result_at_50fps():
    ds = synthetic_detections("straight", rng=2)
    h, xy, hd = _prepare(ds)
    a = link_viterbi(h, xy, hd, 25.0)
    h2 = dict(h, frame=2 * h["frame"], n_frames=2 * (h["n_frames"] - 1) + 1)
    b = link_viterbi(h2, xy, hd, 50.0)
    np.testing.assert_array_equal(a.hypothesis, b.hypothesis)


def test_empty_and_single_hypotheses_are_values():
    h = {"frame": np.zeros(0, int), "u": np.zeros(0), "v": np.zeros(0), "view_angle": np.zeros(0),
         "score": np.zeros(0), "alpha": np.zeros((0, 5)), "key": np.zeros(0, int)}
    tr = link_viterbi(h, np.zeros((0, 2)), np.zeros(0), 25.0)
    assert not tr.success and len(tr.frame) == 0
    one = {k: (v[:0] if False else v) for k, v in h.items()}
    one.update(frame=np.array([3]), score=np.array([1.0]), alpha=np.zeros((1, 5)), key=np.array([0]))
    tr = link_viterbi(one, np.zeros((1, 2)), np.zeros(1), 25.0)
    assert not tr.success and len(tr.frame) == 1


def test_params_misuse_raises():
    ds = synthetic_detections("straight", rng=0)
    h, xy, hd = _prepare(ds)
    with pytest.raises(ValueError, match="heading_offsets"):
        link_viterbi(h, xy, hd, 25.0, ViterbiParams(heading_offsets_deg=[0.0], heading_offset_logp=[0.0, 1.0]))


def _golf_set(rng):
    """One swing (address 40, top 70, finish 95) at (1, 2) facing 90°, plus distractors."""
    rows = [(40, 1.0, 2.0, np.pi / 2, 0.9, 0), (70, 1.02, 2.0, np.pi / 2, 0.7, 1), (95, 1.0, 1.98, np.pi / 2, 0.8, 2)]
    for _ in range(12):
        k = int(rng.integers(0, 3))
        rows.append((int(rng.integers(0, 150)), rng.uniform(-2, 4), rng.uniform(0, 4), rng.uniform(-np.pi, np.pi),
                     rng.uniform(0.5, 1.0), k))
    rows.append((100, 1.0, 2.0, np.pi / 2, 0.95, 0))   # an address *after* the finish: wrong order
    rows.append((20, 1.0, 2.0, -np.pi / 2, 0.95, 2))   # a finish before the address
    a = np.array(rows, float)
    n = len(a)
    h = {"frame": a[:, 0].astype(int), "score": a[:, 4], "key": a[:, 5].astype(int), "alpha": np.zeros((n, 5)),
         "key_names": np.array(["address", "top", "finish"])}
    return h, a[:, 1:3], a[:, 3]


def test_golf_pair_orders_address_top_finish():
    h, xy, hd = _golf_set(np.random.default_rng(0))
    tr = link_golf(h, xy, hd, 25.0, list(h["key_names"]))
    np.testing.assert_array_equal(tr.hypothesis, [0, 1, 2])
    tf, txy, th = golf_trajectory(tr)
    assert tf[0] == 40 and tf[-1] == 95 and np.ptp(txy, axis=0).max() == 0
    # without the top the pair address -> finish remains
    keep = np.arange(len(h["frame"])) != 1
    h2 = {k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == keep.shape else v) for k, v in h.items()}
    tr2 = link_golf(h2, xy[keep], hd[keep], 25.0, list(h["key_names"]))
    np.testing.assert_array_equal(h2["frame"][tr2.hypothesis], [40, 95])


def test_golf_missing_key_names_raise():
    h, xy, hd = _golf_set(np.random.default_rng(0))
    with pytest.raises(ValueError, match="order"):
        link_golf(h, xy, hd, 25.0, ["a", "b"], GolfParams())


def test_interpolate_trajectory_headings_wrap():
    tf, txy, th = interpolate_trajectory(np.array([0, 10]), np.array([[0.0, 0], [1, 0]]),
                                         np.array([np.pi - 0.1, -np.pi + 0.1]))
    assert len(tf) == 11 and np.all(np.abs(np.abs(th) - np.pi) <= 0.1 + 1e-9)
