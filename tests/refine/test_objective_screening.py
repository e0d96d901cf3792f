"""The chain choice's screening refinements in forked worker processes (keypose_flow.refine.screen_parallel):
the same results as the loop in one process, and the fallbacks."""
import multiprocessing

import numpy as np
import pytest

from keypose_flow.refine import screen_parallel as sp
from keypose_flow.refine.likelihood import FRAME_TABLES, FrameTables, PixelLikelihood

needs_fork = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(),
                                reason="no fork start method on this platform")


@needs_fork
def test_fork_map_returns_in_order_what_the_loop_returns():
    data = np.arange(12.0).reshape(4, 3)              # reached by the closure, not pickled
    fn = lambda i: (i, data[i].sum() * 2, np.full(3, i))  # noqa: E731
    out = sp.fork_map(fn, [3, 0, 2, 1], jobs=2)
    ref = [fn(i) for i in (3, 0, 2, 1)]
    assert [o[:2] for o in out] == [r[:2] for r in ref]
    assert all(np.array_equal(o[2], r[2]) for o, r in zip(out, ref))
    assert not sp._TASKS


@needs_fork
def test_fork_map_raises_the_workers_exception():
    def fn(i):
        if i == 2:
            raise ValueError(f"item {i} is bad")
        return i
    with pytest.raises(ValueError, match="item 2 is bad"):
        sp.fork_map(fn, [0, 1, 2, 3], jobs=2)
    assert not sp._TASKS


def test_one_job_runs_here_and_screen_jobs_obeys_the_environment(monkeypatch):
    import os
    pid = os.getpid()
    assert sp.fork_map(lambda i: (i, os.getpid()), [0, 1], jobs=1) == [(0, pid), (1, pid)]
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "1")
    assert sp.screen_jobs(5) == 1
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "2")
    assert sp.screen_jobs(1) == 1
    if "fork" in multiprocessing.get_all_start_methods():
        assert sp.screen_jobs(5) == 2


@needs_fork
def test_a_result_that_does_not_pickle_falls_back_to_this_process(monkeypatch):
    import keypose_flow.refine.windows as windows

    class Local:                                       # a local class: its instances do not pickle
        n_evals = 1

    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "2")
    monkeypatch.setattr(windows, "refine_track", lambda *a, **k: Local())

    class C:
        def __init__(self, name):
            self.name, self.frames, self.key_phases, self.init, self.appearance = (
                name, np.array([0, 10]), np.zeros(2), None, None)

    class S:
        sigma, stride, outlier = 0.0, 2, 0.05          # sigma <= 0: no tables warmed
    out = sp.refine_candidates(lambda c: None, [C("kept"), C("mirror")], S(), None)
    assert out == [None, None]


def test_warm_tables_fills_the_store_a_window_then_reads(rng=np.random.default_rng(0)):
    frames = rng.integers(0, 256, (6, 24, 32, 3), dtype=np.uint8)
    bgs = rng.integers(0, 256, (6, 24, 32, 3), dtype=np.uint8)
    hist = rng.random((13, 8, 8, 8))
    hist /= hist.sum(axis=(1, 2, 3), keepdims=True)

    class D:
        pass
    data = D()
    data.frames, data.backgrounds, data.hist, data.space, data.background_hist = frames, bgs, hist, "hsv", None

    class S:
        sigma, stride, outlier = 12.0, 2, 0.05
    FRAME_TABLES.clear()
    try:
        assert sp.warm_tables(data, np.array([1, 2, 4, 2]), S()) == 3
        assert len(FRAME_TABLES) == 3
        misses = FRAME_TABLES.misses
        w = PixelLikelihood(frames[1:3], hist, "hsv", backgrounds=bgs[1:3], sigma=12.0, stride=2)
        assert FRAME_TABLES.misses == misses              # both frames found
        fresh = PixelLikelihood(frames[1:3], hist, "hsv", backgrounds=bgs[1:3], sigma=12.0, stride=2, tables=None)
        assert np.array_equal(w.q, fresh.q) and np.array_equal(w.log_out, fresh.log_out)
        class S0(S):
            sigma = 0.0
        assert sp.warm_tables(data, np.array([0]), S0()) == 0   # sigma estimated per window: nothing to share
    finally:
        FRAME_TABLES.clear()


@needs_fork
def test_a_forked_child_gets_fresh_store_locks():
    store = FrameTables(1 << 20)
    store._lock.acquire()                              # as if another thread held it at the fork
    try:
        out = sp.fork_map(lambda i: store.get(b"x") is None, [0, 1], jobs=2)
    finally:
        store._lock.release()
    assert out == [True, True]


@pytest.mark.slow   # a walking scene and the refiner with its candidate chains twice: ~20-40 s
@needs_fork
def test_the_refiner_screens_side_by_side_with_the_same_poses(oracle_refiner_inputs, monkeypatch):
    from keypose_flow.engine.hashing import digest_artefact
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner

    inputs = oracle_refiner_inputs
    prm = NelderMeadRefiner.Params(maxfev=60)
    calls = []
    fork_map = sp.fork_map
    monkeypatch.setattr(sp, "fork_map", lambda fn, items, jobs: calls.append(jobs) or fork_map(fn, items, jobs))
    monkeypatch.setattr(sp.log, "warning", lambda *a: calls.append(("fell back", a)))
    out = {}
    for jobs in ("1", "2"):
        monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", jobs)
        FRAME_TABLES.clear()
        out[jobs] = NelderMeadRefiner().run(inputs, prm, Context("refine"))["poses"]
    assert out["1"]["chain_screen_evals"] > 0 and len(out["1"]["chain_names"]) >= 2
    assert calls == [2]                                 # the second run forked two workers, and did not fall back
    assert digest_artefact(out["1"]) == digest_artefact(out["2"])


@needs_fork
def test_two_threads_forking_at_once_get_their_own_work():
    from concurrent.futures import ThreadPoolExecutor
    def job(tag):
        return sp.fork_map(lambda i: (tag, i * i), list(range(4)), jobs=2)
    with ThreadPoolExecutor(2) as ex:
        a, b = ex.map(job, ["a", "b"])
    assert a == [("a", i * i) for i in range(4)] and b == [("b", i * i) for i in range(4)]
    assert not sp._TASKS
