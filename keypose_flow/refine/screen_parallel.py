"""The chain choice's screening refinements side by side on the cores (#18, ``--from refine``).

:func:`~.chains.choose_chain` screens every candidate chain it scores for the record (``kept``, ``mirror``,
``shifted``, the quarter phases) through a reduced refinement of its windows
(:func:`~.windows.refine_track`); the refinements are independent of each other (each candidate's own
initial motion, appearance and seeded optimiser), so :func:`refine_candidates` runs them in worker
processes, one candidate per task, and hands back exactly what the loop in this process would have
computed: the same :class:`~.windows.TrackRefinement` (the optimiser's steps depend only on the
candidate's inputs and the settings' seed) and the appearance each candidate learned on the way. The
image evidence of the screened motions stays in the calling process (it normalises every candidate by the
first one's body pixels, in order).

**Processes by fork.** The workers are forked (copy-on-write: the clip's frames, backgrounds and models are
not pickled; only the candidate's index goes out and its refinement comes back), so this runs on Linux
only (macOS lists ``fork`` but forking without exec is unsafe there with the system frameworks and
OpenCV; Windows has no ``fork``); elsewhere, with one core, inside a worker process (a
``batch``/``sweep``/dask worker already fills the cores) or with ``KEYPOSE_FLOW_FRAME_JOBS=1``
(:func:`keypose_flow.parallel.frame_jobs`), the candidates are refined here, one after the other, as
before. Before forking, the per-frame likelihood tables of every frame the candidates' windows cover are
built once in this process (:func:`warm_tables`, into :data:`~.likelihood.FRAME_TABLES`), so that the
workers share them and the final refinement here finds them too; the tables are equal whichever process
builds them.

Core module: no plugin, no engine.
"""
from __future__ import annotations

import itertools
import logging
import multiprocessing
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .likelihood import FRAME_TABLES, TABLE_BATCH, PixelLikelihood

__all__ = ["refine_candidates", "warm_tables", "screen_jobs"]

log = logging.getLogger(__name__)

#: the work of the forked workers, {token: (function, items)}: set just before a pool forks, removed after
#: (a token per call, so that two stages running in threads never hand each other's work to a worker)
_TASKS: dict = {}
_TOKENS = itertools.count()


def screen_jobs(n_tasks: int) -> int:
    """Worker processes for ``n_tasks`` screening refinements: :func:`keypose_flow.parallel.frame_jobs`
    (the usable cores, 1 inside a worker process, ``$KEYPOSE_FLOW_FRAME_JOBS``), at most ``n_tasks``; 1
    (refine here) off Linux or without the ``fork`` start method."""
    from ..parallel import frame_jobs

    if (n_tasks < 2 or not sys.platform.startswith("linux")
            or "fork" not in multiprocessing.get_all_start_methods()):
        return 1
    return max(1, min(frame_jobs(), int(n_tasks)))


def _run(token: int, i: int):
    fn, items = _TASKS[token]
    return fn(items[i])


def fork_map(fn, items: list, jobs: int) -> list:
    """``[fn(x) for x in items]`` in ``jobs`` forked worker processes (results in order, each pickled back);
    ``jobs <= 1``: in this process. An exception in a worker is raised here; a worker that dies raises
    ``concurrent.futures.process.BrokenProcessPool``."""
    if jobs <= 1 or len(items) <= 1:
        return [fn(x) for x in items]
    token = next(_TOKENS)
    _TASKS[token] = (fn, list(items))
    try:
        with ProcessPoolExecutor(max_workers=min(int(jobs), len(items)),
                                 mp_context=multiprocessing.get_context("fork")) as pool:
            return list(pool.map(_run, [token] * len(items), range(len(items))))
    finally:
        _TASKS.pop(token, None)


def warm_tables(data, frames: np.ndarray, settings) -> int:
    """Build the likelihood's per-frame tables of ``frames`` (indices into ``data.frames``) into
    :data:`~.likelihood.FRAME_TABLES` (what every window's :class:`~.likelihood.PixelLikelihood` over
    them then reads instead of computing). Skipped (returns 0) when the refiner estimates ``sigma`` per
    window (``sigma <= 0``: the tables differ by window), when the store is off, or when the frames' tables
    would take more than half the store (a long clip: they would evict each other). Returns the frames
    built or found."""
    frames = np.unique(np.asarray(frames, np.intp))
    if len(frames) == 0 or float(settings.sigma) <= 0 or FRAME_TABLES.max_bytes <= 0:
        return 0
    H, W = data.frames.shape[1:3]
    s = int(settings.stride)
    per_frame = (-(-H // s)) * (-(-W // s)) * (4 + (4 if data.backgrounds is not None else 0))
    if per_frame * len(frames) > FRAME_TABLES.max_bytes // 2:
        return 0
    # contiguous runs read as slices (a lazy clip reads a run at once), in batches of TABLE_BATCH frames
    for run in np.split(frames, np.flatnonzero(np.diff(frames) > 1) + 1):
        for a in range(int(run[0]), int(run[-1]) + 1, TABLE_BATCH):
            sl = slice(a, min(a + TABLE_BATCH, int(run[-1]) + 1))
            PixelLikelihood(data.frames[sl], data.hist, data.space,
                            backgrounds=None if data.backgrounds is None else data.backgrounds[sl],
                            background_hist=data.background_hist, sigma=settings.sigma, outlier=settings.outlier,
                            stride=s)
    return len(frames)


def refine_candidates(data_of, candidates: list, settings, options) -> list:
    """The screening refinements of ``candidates`` side by side (see the module doc).

    Parameters
    ----------
    data_of : callable
        ``data_of(candidate) -> TrackData`` (may learn and set the candidate's ``appearance``).
    candidates : list of ChainCandidate
        Walking candidates (``frames``, ``key_phases``, ``init``).
    settings : RefineSettings
    options : NelderMeadOptions or ParticleOptions
        The screening's (reduced) options.

    Returns
    -------
    list of TrackRefinement or None
        Per candidate its refinement (what ``refine_track(data_of(c), c.init, track_windows(c.frames,
        c.key_phases, True), settings, options)`` returns here), and its ``appearance`` set as ``data_of``
        would have set it; ``[None] * len(candidates)`` when they are to be refined here one by one
        (:func:`screen_jobs` is 1).
    """
    from .windows import track_windows

    jobs = screen_jobs(len(candidates))
    if jobs <= 1:
        return [None] * len(candidates)
    windows = [track_windows(c.frames, c.key_phases, True) for c in candidates]

    def one(k: int):
        from . import windows as w          # (the module's refine_track, whatever it is at the fork)
        c = candidates[k]
        res = w.refine_track(data_of(c), c.init, windows[k], settings, options)
        return c.appearance, res

    try:
        cover = [np.arange(a, b + 1) for w in windows for a, b in w]
        if cover:
            warm_tables(data_of(candidates[0]), np.concatenate(cover), settings)
        log.info("screening %d candidate chains in %d worker processes", len(candidates), jobs)
        out = fork_map(one, list(range(len(candidates))), jobs)
    except Exception as e:        # e.g. a result that does not pickle, a worker killed: refine them here
        log.warning("screening in %d worker processes failed (%s: %s); the candidates are refined in this "
                    "process", jobs, type(e).__name__, e)
        return [None] * len(candidates)
    for c, (app, _) in zip(candidates, out):
        if c.appearance is None and app is not None:
            c.appearance = app
    log.debug("screened %d candidates in %d worker processes (pid %d)", len(candidates), jobs, os.getpid())
    return [res for _, res in out]
