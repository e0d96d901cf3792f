import numpy as np
import pytest

from keypose_flow.refine.background import (homography_mosaic, masked_median, relative_homographies,
                                            static_median)
from tests.refine.toy_video import toy_video


def grey_error(est, truth, masks):
    g = lambda x: x.astype(float) @ np.array([0.114, 0.587, 0.299])  # BGR -> grey
    keep = ~masks
    return float(np.abs(g(est) - g(truth))[keep].mean())


def test_static_median_recovers_background():
    frames, bgs, masks, _ = toy_video(T=30, moving=False)
    bg = static_median(frames)
    assert bg.shape == frames.shape[1:]
    err = grey_error(np.broadcast_to(bg, frames.shape), bgs, masks)
    assert err < 1.0
    # the person is gone from the median
    assert grey_error(frames, bgs, np.zeros_like(masks)) > err


def test_relative_homographies_chain():
    _, _, _, H_pair = toy_video(T=10)
    H = relative_homographies(H_pair, 5, np.array([-2, 0, 3]))
    want = H_pair[5] @ H_pair[4]
    np.testing.assert_allclose(H[0], want / want[2, 2], atol=1e-9)
    np.testing.assert_allclose(H[1], np.eye(3))
    F = H_pair[8] @ H_pair[7] @ H_pair[6]
    np.testing.assert_allclose(H[2] @ F / (H[2] @ F)[2, 2], np.eye(3), atol=1e-9)


def test_masked_median_ignores_invalid():
    x = np.array([1, 5, 100, 2], float).reshape(4, 1, 1, 1)
    v = np.array([True, True, False, True]).reshape(4, 1, 1)
    med, n = masked_median(x, v)
    assert n[0, 0] == 3 and med[0, 0, 0] == 2


def test_mosaic_moving_camera():
    frames, bgs, masks, H_pair = toy_video(T=40, moving=True)
    est = homography_mosaic(frames, H_pair, k=4, step=3)
    err = grey_error(est, bgs, masks)
    naive = grey_error(np.broadcast_to(static_median(frames), frames.shape), bgs, masks)
    assert err < 3.0 < naive
    # the person pixels are replaced by background in most frames
    body_err = np.abs(est.astype(float) - bgs)[masks].mean()
    assert body_err < 15


def test_misuse_raises():
    with pytest.raises(ValueError, match="H_pair"):
        homography_mosaic(np.zeros((3, 4, 4, 3), np.uint8), np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="uint8"):
        static_median(np.zeros((3, 4, 4, 3), float))
