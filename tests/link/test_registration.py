"""Registration on planar sequences with known homographies (panning and translating camera)."""
import numpy as np
import pytest

from keypose_flow.registration import (ChainParams, ground_to_image_error, register_sequence,
                                       static_registration)
from keypose_flow.registration.synthetic import planar_sequence


@pytest.fixture(scope="module")
def seq():
    return planar_sequence(120, "straight", size=(320, 240), focal_px=350.0, rng=5, texture_res=0.04)


def _walker_error(res, s):
    ring = 0.5 * np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], 1)
    pts = s.walker_xy[:, None, :] + np.concatenate([np.zeros((1, 2)), ring])[None]
    return ground_to_image_error(res.H_ground, s.H_ground, pts).mean(1)


@pytest.mark.slow  # the 300-frame planar sequences (~35 s together)
def test_chain_from_middle_reference_both_ways(seq):
    ref = 60
    res = register_sequence(seq.frames, seq.K, seq.H_ground[ref], ref, boxes=seq.boxes)
    err = _walker_error(res, seq)
    assert res.success and res.valid.all()
    assert err[ref] < 1e-6
    assert err[0] < 2.0 and err[-1] < 2.0, (err[0], err[-1])
    assert err.mean() < 1.0
    assert res.H_ground.shape == (120, 3, 3) and res.inliers.min() >= 20
    # the pair homographies of the background follow the true ground-induced ones within a few pixels
    G = seq.H_ground[1:] @ np.linalg.inv(seq.H_ground[:-1])
    from keypose_flow.camera import apply_homography
    pts = np.array([[60.0, 200.0], [260.0, 200.0], [160.0, 230.0]])
    d = np.linalg.norm(apply_homography(res.H_pair[1:], pts) - apply_homography(G, pts), axis=-1)
    assert np.median(d) < 1.0


@pytest.mark.slow  # the 300-frame planar sequences (~35 s together)
def test_refused_frames_are_bridged_not_raised(seq):
    frames = seq.frames[:40].copy()
    frames[20:23] = 128  # three blank frames: nothing to match
    res = register_sequence(frames, seq.K, seq.H_ground[0], 0, boxes=seq.boxes[:40])
    assert not res.success
    np.testing.assert_array_equal(np.flatnonzero(~res.valid), [20, 21, 22])
    err = _walker_error(res, type(seq)(**{**seq.__dict__, "H_ground": seq.H_ground[:40],
                                          "walker_xy": seq.walker_xy[:40]}))
    assert err[23:].max() < 2.0          # the chain recovers from the keyframes after the gap
    assert err[20:23].max() < 10.0       # bridged by interpolation


def test_static_registration_contract():
    H = np.array([[500.0, 10, 300], [0, -20, 400], [0, 0.05, 1]])
    art = static_registration(7, 2 * H).to_artefact()
    assert art["H_ground"].shape == (7, 3, 3) and art["static"] is True
    np.testing.assert_allclose(art["H_ground"][3], H)
    np.testing.assert_allclose(art["H_pair"], np.repeat(np.eye(3)[None], 7, 0))
    assert art["valid"].all() and art["inliers"].dtype == np.int64


def test_misuse_raises():
    f = np.zeros((3, 20, 20, 3), np.uint8)
    with pytest.raises(ValueError, match="ref_frame"):
        register_sequence(f, np.eye(3), np.eye(3), ref_frame=5)
    with pytest.raises(ValueError, match="detector"):
        register_sequence(f, np.eye(3), np.eye(3), params=ChainParams(detector="surf"))


@pytest.mark.slow  # the 300-frame planar sequences (~35 s together)
def test_parallax_test_keeps_the_wall_band_out_of_the_fit(seq):
    """The wall's lower band lies below the horizon and follows the ground homography to within a pixel
    between neighbouring frames; without the parallax test over the keyframe baseline the chain drifts."""
    on = _walker_error(register_sequence(seq.frames, seq.K, seq.H_ground[0], 0, boxes=seq.boxes), seq)
    off = _walker_error(register_sequence(seq.frames, seq.K, seq.H_ground[0], 0, boxes=seq.boxes,
                                          params=ChainParams(verify_height_m=0.0)), seq)
    assert on[-1] < 1.0 and on.max() < 1.5, (on[-1], on.max())
    assert off[-1] > 2 * on[-1], (off[-1], on[-1])


def test_feature_prefetch_threads_do_not_change_the_chain(seq, monkeypatch):
    """Features computed ahead in two threads (KEYPOSE_FLOW_FRAME_JOBS=2) give the same registration."""
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "1")
    one = register_sequence(seq.frames[:40], seq.K, seq.H_ground[20], 20, boxes=seq.boxes[:40])
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "2")
    two = register_sequence(seq.frames[:40], seq.K, seq.H_ground[20], 20, boxes=seq.boxes[:40])
    assert one.valid.sum() > 35
    np.testing.assert_array_equal(two.H_ground, one.H_ground)
    for k in ("H_pair", "inliers", "valid", "pair_inliers", "keyframes"):
        np.testing.assert_array_equal(getattr(two, k), getattr(one, k), err_msg=k)
