"""Second-pass cycle, response-peak timing and edge counts of linker/viterbi."""
import numpy as np
import pytest

from keypose_flow.linking import ViterbiParams, link_viterbi
from keypose_flow.linking.synthetic import score_track, synthetic_detections
from keypose_flow.linking.timing import refine_key_times
from keypose_flow.linking.viterbi import _edge_misses


def _refine(hf, hh, hs, frame=201, heading=0.0, b_ref=0.5, window=5):
    n = len(hf)
    t, f, xy = refine_key_times(np.array([frame]), np.zeros((1, 2)), np.array([heading]), np.zeros(1, int),
                                np.asarray(hf), np.zeros((n, 2)), np.asarray(hh, float), np.zeros(n, int),
                                np.asarray(hs, float), b_ref, window)
    return t[0], f[0]


def test_timing_centroid_of_the_peak_between_two_equal_responses():
    # 05_01 s0 of the eval scenes: equal responses 3 frames before and 2 after the key posture at 204
    t, f = _refine([201, 203, 206], [0.0, 0.1, 0.0], [0.745, 0.72, 0.74])
    assert 203.0 <= t <= 204.0 and f in (203, 204)


def test_timing_ignores_mirror_headings_other_keys_far_responses_and_weak_ones():
    # the mirrored heading (pi away), a response outside the window and one below b_ref do not pull
    t, f = _refine([201, 204, 212, 203], [0.0, np.pi, 0.0, 0.0], [0.745, 0.9, 0.9, 0.45])
    assert (t, f) == (201.0, 201)
    hf, hxy = np.array([201, 204]), np.array([[0.0, 0.0], [2.0, 0.0]])   # 2 m away: another person
    t2, _, _ = refine_key_times(np.array([201]), np.zeros((1, 2)), np.zeros(1), np.zeros(1, int), hf, hxy,
                                np.zeros(2), np.zeros(2, int), np.array([0.7, 0.9]), 0.5, 5)
    assert t2[0] == 201.0


def test_timing_window_zero_keeps_the_frames():
    t, f = _refine([201, 203, 206], [0.0, 0.0, 0.0], [0.745, 0.72, 0.74], window=0)
    assert (t, f) == (201.0, 201)


def test_soft_edge_count_counts_a_key_posture_the_floor_misses():
    # 84 frames after the last detection at a period of 28 hold 3 key postures; Nc 28.3 floors to 2
    assert _edge_misses(np.array([85.0]), 28.3, 1)[0] == 2
    soft = _edge_misses(np.array([85.0]), 28.3, 1, sigma=5.0)[0]
    assert 2.3 < soft < 2.7
    assert _edge_misses(np.array([1.0]), 28.3, 1, sigma=5.0)[0] < 1e-6


def test_second_pass_measures_the_period_and_retains_more_of_a_fast_cadence():
    # a walker cycling in 27 frames linked with the paper's Nc = 30: the first pass' windows fit, but its
    # edge counts and ring are off; the second pass links with the measured period (seeds 0-19: recall
    # 0.986 vs 0.957 without; at 24 frames the first pass already fails and the second does not help)
    from keypose_flow.linking import ground_positions, world_headings
    rec = {True: [], False: []}
    for seed in range(20):
        ds = synthetic_detections("straight", n_frames=300, period=27.0, speed=1.35, rng=seed)
        h = ds.hypotheses
        xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
        hd = world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)
        for on in (True, False):
            tr = link_viterbi(h, xy, hd, ds.fps, ViterbiParams(cycle_from_path=on))
            if on:
                assert "second pass: Nc 2" in tr.message or "second pass" not in tr.message
            rec[on].append(score_track(tr, ds.key_frames, ds.key_heading, ds.detected)["recall_detected"])
    assert np.mean(rec[True]) > np.mean(rec[False]) + 0.01
    assert np.mean(rec[True]) >= 0.95


def test_edge_count_is_validated():
    ds = synthetic_detections("straight", n_frames=100, rng=0)
    with pytest.raises(ValueError, match="edge_count"):
        link_viterbi(ds.hypotheses, np.zeros((len(ds.hypotheses["frame"]), 2)),
                     np.zeros(len(ds.hypotheses["frame"])), 25.0, ViterbiParams(edge_count="ceil"))


def test_rival_chain_is_scored_on_the_retained_paths_scale():
    # the retained path is the optimum of its own objective, so a rival scored with the same constants
    # (Nc, dc and b_ref of the retained pass) can never score higher
    from keypose_flow.linking import ground_positions, rival_chain, world_headings
    for seed in range(8):
        ds = synthetic_detections("circle", n_frames=300, period=27.0, speed=1.35, rng=seed)
        h = ds.hypotheses
        xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
        hd = world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)
        tr = link_viterbi(h, xy, hd, ds.fps, ViterbiParams())
        assert tr.params is not None and tr.b_ref > 0 and not tr.params.cycle_from_path
        rv = rival_chain(h, xy, hd, ds.fps, tr, ViterbiParams())
        if rv.success:
            assert rv.score <= tr.score + 1e-9
