"""Per-frame work split over the cores: contiguous frame chunks, results concatenated in frame order.

The core modules (detection, registration, backgrounds) call :func:`map_chunks` with a function of one
chunk ``(lo, hi)``; every chunk's result depends only on its own frames (plus fixed context frames
either side), so the concatenated result is identical to the one-process loop, whatever the number of
workers. How many workers: :func:`frame_jobs` — ``$KEYPOSE_FLOW_FRAME_JOBS``, else the cores this
process may use, and 1 inside a worker process (a ``batch``/``sweep`` worker, a dask worker: the outer
level already fills the cores).

This module imports nothing heavy; joblib is imported when work is actually split.
"""
from __future__ import annotations

import logging
import os
import sys
from typing import Any, Callable, Iterator, Sequence

__all__ = ["frame_jobs", "chunk_bounds", "map_chunks", "imap_chunks", "limit_blas_threads"]

log = logging.getLogger(__name__)


def frame_jobs() -> int:
    """Workers for per-frame work: ``$KEYPOSE_FLOW_FRAME_JOBS``, else the usable cores, else 1 in a child
    process (joblib/loky, multiprocessing and dask workers are child processes)."""
    env = os.environ.get("KEYPOSE_FLOW_FRAME_JOBS", "").strip()
    if env:
        try:
            n = int(env)
        except ValueError:
            raise ValueError(f"KEYPOSE_FLOW_FRAME_JOBS={env!r} is not an integer; unset it or give e.g. 2"
                             ) from None
        return max(1, n)
    # a child process of multiprocessing (joblib/loky, dask workers) has it imported; an interpreter that
    # never imported it is no child, and a cached rerun need not import it (issue 18)
    mp = sys.modules.get("multiprocessing")
    if mp is not None and mp.parent_process() is not None:
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def chunk_bounds(n: int, n_chunks: int) -> list[tuple[int, int]]:
    """``n_chunks`` contiguous ``(lo, hi)`` ranges covering ``range(n)``, sizes differing by at most 1
    (fewer when ``n < n_chunks``; none when ``n == 0``)."""
    n_chunks = max(1, min(int(n_chunks), int(n)))
    if n <= 0:
        return []
    edges = [round(i * n / n_chunks) for i in range(n_chunks + 1)]
    return [(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def limit_blas_threads(n: int = 1) -> None:
    """Default the BLAS/OpenMP thread pools to ``n`` threads (``OPENBLAS_NUM_THREADS``,
    ``OMP_NUM_THREADS``, ``MKL_NUM_THREADS``; a value the user set is kept).

    Both cores are already used by stages running side by side and by per-frame work split over
    processes; BLAS threads on top of that oversubscribe them (the refiner's matrices are small). It
    takes effect only before numpy is first imported: the command line calls it first thing.
    """
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, str(int(n)))


def _plan(n: int, jobs: int | None, min_chunk: int, chunks_per_job: int, max_chunk: int | None
          ) -> tuple[int, list[tuple[int, int]]]:
    jobs = frame_jobs() if jobs is None else max(1, int(jobs))
    n_chunks = min(jobs * max(1, chunks_per_job), max(1, n // max(1, min_chunk)))
    if max_chunk:
        n_chunks = max(n_chunks, -(-n // max(1, int(max_chunk))))
    if jobs <= 1 or n_chunks <= 1:
        n_chunks = max(1, -(-n // int(max_chunk))) if max_chunk else 1
        return 1, chunk_bounds(n, n_chunks)
    return jobs, chunk_bounds(n, n_chunks)


def map_chunks(fn: Callable[..., Any], n: int, args: Sequence = (), *, jobs: int | None = None,
               min_chunk: int = 16, chunks_per_job: int = 2, backend: str = "loky",
               progress: Callable | None = None, max_chunk: int | None = None) -> list[Any]:
    """``[fn(lo, hi, *args) for (lo, hi) in chunks]`` over contiguous chunks of ``range(n)``, in order.

    Parameters
    ----------
    fn : callable
        ``fn(lo, hi, *args)``; a module-level function when ``backend`` uses processes (it is pickled).
    n : int
        Number of frames.
    args : sequence
        Passed to every call (large numpy arrays are memory-mapped by joblib, not copied per chunk).
    jobs : int, optional
        Workers; default :func:`frame_jobs`. 1 (or ``n < 2 * min_chunk``) runs one chunk in this process.
    min_chunk : int
        No chunk is smaller than this many frames (a worker's start-up and the context frames at the
        chunk's ends must pay off).
    chunks_per_job : int
        Chunks per worker (finer chunks balance uneven frames and move the progress bar).
    backend : {"loky", "threading"}
        Processes (code holding the GIL between short OpenCV calls) or threads (long GIL-free calls).
    progress : callable, optional
        Wraps the iterator of finished chunks (a progress bar over chunks).
    max_chunk : int, optional
        No chunk is longer than this many frames (a chunk of a lazy clip is read into memory); with one
        worker the chunks then run one after the other in this process.

    Returns
    -------
    list
        One result per chunk, in frame order.
    """
    jobs, bounds = _plan(n, jobs, min_chunk, chunks_per_job, max_chunk)
    if jobs <= 1 or len(bounds) <= 1:
        return [fn(lo, hi, *args) for lo, hi in bounds]
    from joblib import Parallel, delayed
    par = Parallel(n_jobs=min(jobs, len(bounds)), backend=backend, return_as="generator")
    it = par(delayed(fn)(lo, hi, *args) for lo, hi in bounds)
    if progress is not None:
        it = progress(it)
    out = list(it)
    log.debug("map_chunks: %d frames in %d chunks over %d %s workers", n, len(bounds), jobs, backend)
    return out


def imap_chunks(fn: Callable[..., Any], n: int, args: Sequence = (), *, jobs: int | None = None,
                min_chunk: int = 16, chunks_per_job: int = 2, max_chunk: int | None = None,
                backend: str = "threading") -> Iterator[tuple[tuple[int, int], Any]]:
    """``((lo, hi), fn(lo, hi, *args))`` over contiguous chunks of ``range(n)``, yielded in frame order
    as they are done: a consumer writes each result out (e.g. into a spool) before the next arrives,
    so at most a few chunks' results are held (joblib dispatches ``2 * jobs`` ahead).

    Parameters
    ----------
    fn, n, args, jobs, min_chunk, chunks_per_job
        As :func:`map_chunks`.
    max_chunk : int, optional
        No chunk is longer than this many frames (bounds the memory of a long clip; with one worker the
        chunks run one after the other in this process).
    backend : {"threading", "loky"}
        Threads by default (the work releases the GIL: OpenCV and numpy on whole images).

    Yields
    ------
    ((lo, hi), result)
    """
    jobs, bounds = _plan(n, jobs, min_chunk, chunks_per_job, max_chunk)
    if jobs <= 1 or len(bounds) <= 1:
        for lo, hi in bounds:
            yield (lo, hi), fn(lo, hi, *args)
        return
    from joblib import Parallel, delayed
    par = Parallel(n_jobs=min(jobs, len(bounds)), backend=backend, return_as="generator")
    it = par(delayed(fn)(lo, hi, *args) for lo, hi in bounds)
    yield from zip(bounds, it)
    log.debug("imap_chunks: %d frames in %d chunks over %d %s workers", n, len(bounds), jobs, backend)
