"""The detector's and the registration's frame loops split over workers give the one-process result."""
from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from keypose_flow.detect.detector import DetectorConfig, _match_video, detect
from keypose_flow.detect.parallel import match_video_chunked
from keypose_flow.parallel import chunk_bounds, frame_jobs, map_chunks

from .detect_shapes import clutter_frame, paste, stick_figure, toy_bank


def _square(lo, hi, x):
    return x[lo:hi] ** 2


def _where(lo, hi):
    return (lo, hi, multiprocessing.parent_process() is not None)


@pytest.mark.parametrize("n,k", [(0, 3), (1, 4), (10, 3), (17, 4), (100, 7)])
def test_chunk_bounds_cover_every_frame_once_in_order(n, k):
    b = chunk_bounds(n, k)
    assert [i for lo, hi in b for i in range(lo, hi)] == list(range(n))
    if n:
        sizes = [hi - lo for lo, hi in b]
        assert len(b) == min(k, n) and max(sizes) - min(sizes) <= 1


def test_map_chunks_concatenates_in_frame_order_in_worker_processes():
    x = np.arange(97.0)
    parts = map_chunks(_square, len(x), (x,), jobs=2, min_chunk=10, chunks_per_job=3)
    assert len(parts) == 6
    np.testing.assert_array_equal(np.concatenate(parts), x ** 2)
    where = map_chunks(_where, 40, jobs=2, min_chunk=10)
    assert [w[:2] for w in where] == chunk_bounds(40, 4) and all(w[2] for w in where)
    # too few frames for two chunks, or one job: one call in this process
    assert map_chunks(_where, 15, jobs=2, min_chunk=10) == [(0, 15, False)]
    assert map_chunks(_where, 40, jobs=1) == [(0, 40, False)]
    assert map_chunks(_where, 0, jobs=2) == []


def test_frame_jobs_environment(monkeypatch):
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "3")
    assert frame_jobs() == 3
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "x")
    with pytest.raises(ValueError, match="KEYPOSE_FLOW_FRAME_JOBS"):
        frame_jobs()
    monkeypatch.delenv("KEYPOSE_FLOW_FRAME_JOBS")
    assert frame_jobs() >= 1


@pytest.fixture(scope="module")
def walking_video():
    """40 frames: a stick figure opening and closing its legs while it crosses clutter."""
    rng = np.random.default_rng(11)
    bg = clutter_frame(rng, n_lines=10)
    frames = []
    for t in range(40):
        f = bg.copy()
        m, a = stick_figure(80, 0.12 + 0.12 * np.sin(t / 3.0))
        paste(f, m, a, (60 + 5 * t, 210))
        frames.append(f)
    return np.stack(frames), toy_bank(heights=(70, 80, 90), spreads=(0.06, 0.15, 0.24))


def test_chunked_matching_equals_the_one_process_loop(walking_video):
    frames, bank = walking_video
    cfg = DetectorConfig()
    group = bank.key * len(bank.view_angles) + bank.view
    norm = (bank.height_px.min() / bank.height_px) ** cfg.scale_exponent
    ref = _match_video(frames, bank, cfg, norm, group)
    assert len(ref["frame"]) > 40 and set(np.unique(ref["frame"])) == set(range(40))
    got = match_video_chunked(frames, bank, cfg, norm, group, jobs=3, min_chunk=4)   # 6 chunks
    for k in ref:
        np.testing.assert_array_equal(got[k], ref[k], err_msg=k)


def test_detect_output_does_not_depend_on_frame_jobs(walking_video, monkeypatch):
    frames, bank = walking_video
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "1")
    one = detect(frames, bank, DetectorConfig(top_k=3))
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "2")
    two = detect(frames, bank, DetectorConfig(top_k=3))
    assert one.keys() == two.keys() and len(one["frame"]) > 0
    for k in one:
        np.testing.assert_array_equal(np.asarray(two[k]), np.asarray(one[k]), err_msg=k)
