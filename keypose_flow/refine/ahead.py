"""A refinement computed in a forked child process while the stage's process goes on (#18,
``--from refine``).

The refiner stage of a walking track screens its candidate chains (:func:`~.chains.choose_chain`, on
both cores: :mod:`.screen_parallel`), then refines the winner on the full budget and, when the choice is
ambiguous, the runner-up too. Both full refinements used to run one after the other in the stage's
process, with the second core idle. Now the runner-up's runs in a child process (:class:`Refinements`)
while the stage's process refines the winner.

**The same outputs.** A child computes exactly what the stage's process would have computed: the same
function on the same inputs (the optimisers are seeded from the settings), its result pickled back;
nothing a refinement reads is shared mutable state except the per-frame table stores
(:data:`~.likelihood.FRAME_TABLES`, the edge term's), whose values never depend on what they hold.

**Measured and not kept: the kept chain's refinement on speculation.** Started in a child at the start of
the screening (the kept chain won on 23 of the 32 walking test scenes at 800ba36) it kept the outputs but,
on the loaded 2-core machine of 2026-12-18, cost 10-15 % more CPU in all and never shortened the stage
(at nice +10 the child starved once the stage waited for it: 58 -> 76 s; at nice 0: 63.8 -> 78.8 s,
docs/notes/2026-12-18e-objective.md). The runner-up's refinement is no speculation: it is needed.

**When not.** Only where :mod:`.screen_parallel` forks (Linux, the ``fork`` start method, two or more
usable cores: :func:`~.screen_parallel.screen_jobs`); with one job (``KEYPOSE_FLOW_FRAME_JOBS=1``,
inside a batch/sweep/dask worker) everything runs in the stage's process as before. A child that fails
(an exception, a result that does not pickle, killed) is reported by :meth:`Ahead.result` returning
None after a warning, and the stage then computes the refinement itself.

Core module: no plugin, no engine.
"""
from __future__ import annotations

import itertools
import logging
import threading
import time

__all__ = ["Ahead", "start", "Refinements", "cancel_pending"]

log = logging.getLogger(__name__)

#: the work of the children, {token: function}: set just before a fork, removed after (the child has its
#: copy; a token per call, so that two stages in threads never swap work)
_TASKS: dict = {}
_TOKENS = itertools.count()


def _child(token: int, conn) -> None:
    """Run the task in the child and send ``(True, value)`` or ``(False, message)`` back."""
    try:
        try:
            value = (True, _TASKS[token]())
        except BaseException as e:               # noqa: BLE001 - reported to the parent, which recomputes
            value = (False, f"{type(e).__name__}: {e}")
        try:
            conn.send(value)
        except Exception as e:                   # noqa: BLE001 - e.g. a result that does not pickle
            conn.send((False, f"the result could not be sent back ({type(e).__name__}: {e})"))
    finally:
        conn.close()


class Ahead:
    """``fn()`` computed in a forked child process; :meth:`result` collects it, :meth:`cancel` ends it.

    Parameters
    ----------
    fn : callable
        No arguments; reached by the child through the fork (not pickled). Its result is pickled back.
    name : str
        For the log.

    Notes
    -----
    Use :func:`start`, which returns None where forking is not possible. Every ``Ahead`` must be
    collected or cancelled (the child stays until then).
    """

    def __init__(self, fn, name: str = "refinement"):
        import multiprocessing                   # (not at import: a cached stage never forks)

        ctx = multiprocessing.get_context("fork")
        self.name = str(name)
        self._recv, send = ctx.Pipe(duplex=False)
        token = next(_TOKENS)
        _TASKS[token] = fn
        try:
            self._proc = ctx.Process(target=_child, args=(token, send), name=f"ahead-{self.name}")
            self._proc.start()
        finally:
            _TASKS.pop(token, None)
            send.close()
        self._t0 = time.perf_counter()
        self._done = False

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def result(self):
        """The child's ``fn()`` (waits for it), or None after a warning when the child failed (an
        exception, a result that does not pickle, the process killed): the caller computes it itself."""
        if self._done:
            raise RuntimeError(f"Ahead({self.name!r}): result() or cancel() was already called")
        self._done = True
        try:
            ok, value = self._recv.recv()
        except (EOFError, OSError) as e:
            ok, value = False, f"the child process ended without a result ({type(e).__name__})"
        finally:
            self._recv.close()
            self._proc.join()
            self._proc.close()
        if not ok:
            log.warning("the %s computed ahead in a child process failed (%s); it is computed in this process",
                        self.name, value)
            return None
        log.debug("the %s computed ahead collected after %.1f s", self.name, time.perf_counter() - self._t0)
        return value

    def cancel(self) -> None:
        """End the child (its work is dropped); does nothing once collected or cancelled."""
        if self._done:
            return
        self._done = True
        try:
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc.join()
            self._proc.close()
        finally:
            self._recv.close()
        log.debug("the %s computed ahead was dropped after %.1f s", self.name, time.perf_counter() - self._t0)


def start(fn, name: str) -> Ahead | None:
    """``fn()`` in a forked child process (:class:`Ahead`), or None when the stage should compute it
    itself: where :mod:`.screen_parallel` would not fork (:func:`~.screen_parallel.screen_jobs` of two
    tasks is 1: not Linux, no ``fork``, one usable core or ``KEYPOSE_FLOW_FRAME_JOBS=1``, inside a worker
    process), or when the fork fails (a warning)."""
    from .screen_parallel import screen_jobs

    if screen_jobs(2) <= 1:
        return None
    try:
        return Ahead(fn, name)
    except OSError as e:                          # e.g. no memory or process slots for the fork
        log.warning("could not fork a process for the %s (%s); it is computed in this process", name, e)
        return None


#: the Refinements created in each thread and not yet cancelled ({thread id: [Refinements]}), so that a stage
#: can end the children it started whatever happened (:func:`cancel_pending`)
_PENDING: dict[int, list] = {}
_PENDING_LOCK = threading.Lock()


def cancel_pending() -> None:
    """End every child of the :class:`Refinements` created in this thread and not collected (a refiner
    stage calls it when it ends, also when it raises)."""
    with _PENDING_LOCK:
        mine = _PENDING.pop(threading.get_ident(), [])
    for r in mine:
        r.cancel()


class Refinements:
    """The full refinements of a refiner stage computed ahead, by chain name (the stage's bookkeeping).

    :meth:`start` forks one (nothing when :func:`start` would not fork, or when that chain's is already
    running), :meth:`result` collects it (None: not computed ahead, or failed: the stage computes it),
    :meth:`cancel` ends all that were not collected (and so does :func:`cancel_pending` in the thread that
    created it).
    """

    def __init__(self):
        self._running: dict[str, Ahead] = {}
        with _PENDING_LOCK:
            _PENDING.setdefault(threading.get_ident(), []).append(self)

    def start(self, name: str, fn) -> bool:
        """Compute chain ``name``'s refinement ``fn()`` in a child (:func:`start`); whether a child runs it."""
        if name in self._running:
            return True
        a = start(fn, f"{name} chain's full refinement")
        if a is not None:
            self._running[name] = a
        return a is not None

    def result(self, name: str):
        """Chain ``name``'s TrackRefinement computed ahead, or None (then compute it)."""
        a = self._running.pop(name, None)
        return None if a is None else a.result()

    def cancel(self) -> None:
        """End every refinement not collected."""
        while self._running:
            self._running.popitem()[1].cancel()
