"""Per-frame work split over frame chunks gives the one-call result (speed, issue 18)."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.parallel import chunk_bounds, imap_chunks, limit_blas_threads
from keypose_flow.refine.background import homography_mosaic
from tests.refine.toy_video import toy_video


def _span(lo, hi, scale):
    return np.arange(lo, hi) * scale


@pytest.mark.parametrize("jobs,max_chunk", [(1, None), (1, 7), (2, None), (3, 5)])
def test_imap_chunks_yields_every_frame_once_in_order(jobs, max_chunk):
    got = list(imap_chunks(_span, 23, (2,), jobs=jobs, min_chunk=3, max_chunk=max_chunk))
    bounds = [b for b, _ in got]
    assert bounds[0][0] == 0 and bounds[-1][1] == 23
    assert all(a[1] == b[0] for a, b in zip(bounds[:-1], bounds[1:]))
    if max_chunk:
        assert max(hi - lo for lo, hi in bounds) <= max_chunk
    np.testing.assert_array_equal(np.concatenate([r for _, r in got]), np.arange(23) * 2)
    assert list(imap_chunks(_span, 0, (2,), jobs=jobs)) == []


def test_chunk_bounds_cover_the_range():
    assert chunk_bounds(10, 3) == [(0, 3), (3, 7), (7, 10)]
    assert chunk_bounds(2, 5) == [(0, 1), (1, 2)]


def test_limit_blas_threads_keeps_what_the_user_set(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    limit_blas_threads()
    import os
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3" and os.environ["MKL_NUM_THREADS"] == "1"


@pytest.mark.parametrize("with_masks", [False, True])
def test_mosaic_over_frame_chunks_equals_the_whole_clip(with_masks):
    """The background stage's chunks (each with its k * step neighbours, targets only) are the one-call
    mosaic bit for bit, in threads too, with and without person masks."""
    from keypose_flow_plugins.background.homography_mosaic import Params, _mosaic_chunk

    frames, _, masks, H_pair = toy_video(T=30, moving=True)
    p = Params(k=3, step=2)
    m = masks if with_masks else None
    whole = homography_mosaic(frames, H_pair, k=p.k, step=p.step, min_samples=p.min_samples, gain=p.gain,
                              person_masks=m)
    for jobs, max_chunk in ((1, 8), (2, None), (2, 4)):
        parts = list(imap_chunks(_mosaic_chunk, len(frames), (frames, H_pair, p, m), jobs=jobs, min_chunk=3,
                                 max_chunk=max_chunk))
        assert len(parts) > 1
        np.testing.assert_array_equal(np.concatenate([r for _, r in parts]), whole)
    # targets of a sub-range alone
    part = homography_mosaic(frames, H_pair, k=p.k, step=p.step, person_masks=m, targets=(11, 17))
    np.testing.assert_array_equal(part, whole[11:17])
