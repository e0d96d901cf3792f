"""Refinements computed in a forked child process (keypose_flow.refine.ahead): the child's value comes back
as computed, a failing child is reported as None (the stage then computes it), a cancelled child ends, and
the refiner's outputs are the same with and without the runner-up refined in a child."""
import multiprocessing
import os
import time

import numpy as np
import pytest

from keypose_flow.refine import ahead as ah

needs_fork = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods()
                                or not os.uname().sysname == "Linux", reason="forks on Linux only")


@pytest.fixture
def two_jobs(monkeypatch):
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "2")


@needs_fork
def test_the_child_returns_what_the_function_returns(two_jobs):
    data = np.arange(12.0).reshape(3, 4)                  # reached through the fork, not pickled
    a = ah.start(lambda: (data.sum(axis=0), {"n": len(data)}, os.getpid()), "test")
    assert a is not None
    s, d, pid = a.result()
    assert np.array_equal(s, data.sum(axis=0)) and d == {"n": 3}
    assert pid != os.getpid()
    assert not ah._TASKS


@needs_fork
def test_an_exception_or_a_result_that_does_not_pickle_gives_none_and_a_warning(two_jobs, caplog):
    def fail():
        raise ValueError("no such window")
    assert ah.start(fail, "test").result() is None
    assert "ValueError: no such window" in caplog.text
    assert ah.start(lambda: (lambda: 0), "test").result() is None     # a lambda does not pickle
    assert "could not be sent back" in caplog.text


@needs_fork
def test_a_killed_child_gives_none(two_jobs, caplog):
    a = ah.start(lambda: time.sleep(30), "test")
    os.kill(a.pid, 9)
    t0 = time.perf_counter()
    assert a.result() is None and time.perf_counter() - t0 < 10
    assert "ended without a result" in caplog.text


@needs_fork
def test_cancel_ends_the_child_at_once(two_jobs):
    a = ah.start(lambda: time.sleep(30), "test")
    t0 = time.perf_counter()
    a.cancel()
    assert time.perf_counter() - t0 < 10
    a.cancel()                                            # a second time: nothing
    with pytest.raises(RuntimeError, match="already"):
        a.result()


def test_one_job_computes_nothing_ahead(monkeypatch):
    monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", "1")
    assert ah.start(lambda: 1, "test") is None
    r = ah.Refinements()
    assert not r.start("kept", lambda: 1)
    assert r.result("kept") is None                       # the stage computes it itself


@needs_fork
def test_refinements_collect_and_cancel(two_jobs):
    r = ah.Refinements()
    assert r.start("kept", lambda: "k")
    assert r.start("kept", lambda: "other")               # already running: the first one stays
    assert r.result("kept") == "k" and r.result("kept") is None
    assert r.start("shifted", lambda: time.sleep(30))
    t0 = time.perf_counter()
    r.cancel()
    assert time.perf_counter() - t0 < 10 and r.result("shifted") is None


@needs_fork
def test_cancel_pending_ends_what_this_thread_started(two_jobs):
    r = ah.Refinements()
    assert r.start("kept", lambda: time.sleep(30))
    proc = r._running["kept"]._proc
    t0 = time.perf_counter()
    ah.cancel_pending()                                   # what a refiner stage does when it ends
    assert time.perf_counter() - t0 < 10 and r.result("kept") is None
    with pytest.raises(ValueError):                       # the process object is closed: the child is gone
        proc.is_alive()


@pytest.mark.slow   # a walking scene and the refiner with its candidate chains twice: ~30-60 s
@needs_fork
def test_the_refiner_gives_the_same_poses_with_the_runner_up_in_a_child(oracle_refiner_inputs, monkeypatch):
    from keypose_flow.engine.hashing import digest_artefact
    from keypose_flow.engine.stage import Context
    from keypose_flow.refine.likelihood import FRAME_TABLES
    from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner

    inputs = oracle_refiner_inputs
    # ambiguity_margin 100: every choice is ambiguous, so the runner-up is refined beside the winner too
    prm = NelderMeadRefiner.Params(maxfev=60, ambiguity_margin=100.0)
    started = []
    start = ah.start

    used = []          # the child's result came back (a failed child is recomputed silently: same digest)

    def counted(fn, name):
        a = start(fn, name)
        started.append((os.environ["KEYPOSE_FLOW_FRAME_JOBS"], name, a is not None))
        if a is not None:
            result = a.result

            def collected():
                r = result()
                used.append(r is not None)
                return r
            a.result = collected
        return a
    monkeypatch.setattr(ah, "start", counted)
    out = {}
    for jobs in ("1", "2"):
        monkeypatch.setenv("KEYPOSE_FLOW_FRAME_JOBS", jobs)
        FRAME_TABLES.clear()
        out[jobs] = NelderMeadRefiner().run(inputs, prm, Context("refine"))["poses"]
    assert "runner_up" in out["1"] and "runner_up" in out["2"]
    assert [ok for jobs, _, ok in started if jobs == "1"] == [False]            # one job: nothing forked
    assert [ok for jobs, _, ok in started if jobs == "2"] == [True]             # the runner-up in a child
    assert used == [True]                                                       # and its result was used
    assert digest_artefact(out["1"]) == digest_artefact(out["2"])
