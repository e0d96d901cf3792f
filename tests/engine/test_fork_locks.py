"""A forked child gets fresh engine locks: a lock that another thread of the parent held at the fork
must not block the child's lazy reads (keypose_flow.refine.screen_parallel forks from a runner whose
stages run in threads)."""
import os
import sys
import threading

import numpy as np
import pytest

from keypose_flow.engine import arrays

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux only")


def _child_status(fn) -> int:
    """Run ``fn`` in a forked child (exit 0 when it returns True within its own timeouts); the status."""
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        ok = False
        try:
            ok = bool(fn())
        finally:
            os._exit(0 if ok else 3)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


@pytest.mark.parametrize("which", ["files", "spool"])
def test_lock_held_by_another_thread_at_fork_is_fresh_in_the_child(tmp_path, which):
    spool = arrays.ArraySpool(str(tmp_path / "s.h5"), (4, 3), np.float32)
    lock = arrays._files_lock if which == "files" else spool._lock
    held, release = threading.Event(), threading.Event()

    def hold():
        with lock:
            held.set()
            release.wait(10)

    t = threading.Thread(target=hold, daemon=True)
    t.start()
    assert held.wait(5)
    try:
        def child():
            now = arrays._files_lock if which == "files" else spool._lock
            return now is not lock and now.acquire(timeout=2)
        assert _child_status(child) == 0
    finally:
        release.set()
        t.join(5)
    # the parent's lock is the same object, and free again
    assert (arrays._files_lock if which == "files" else spool._lock) is lock
    assert lock.acquire(timeout=1)
    lock.release()
