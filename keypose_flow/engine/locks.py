"""Per-key lock files: ``O_EXCL`` creation, pid + host inside, heartbeat, stale locks broken.

A lock is stale when its holder is a dead process on this host, or when its heartbeat (the file's
mtime, refreshed every ``heartbeat`` seconds while held) is older than ``stale_after`` seconds (a
holder on another host, or a reused pid). Breaking a stale lock is itself guarded by an ``O_EXCL``
``.break`` file and a re-read of the lock's nonce, so two waiters never both break and steal it.
"""
from __future__ import annotations

import json
import logging
import os
import socket
import threading
import time
import uuid
from pathlib import Path
from typing import Callable, TypeVar

__all__ = ["KeyLock", "acquire", "lock_is_stale"]

log = logging.getLogger(__name__)
HOST = socket.gethostname()
T = TypeVar("T")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def lock_is_stale(path: Path, stale_after: float) -> tuple[bool, dict | None]:
    """(stale?, lock content) of an existing lock file."""
    info = _read(path)
    try:
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return False, None
    if info is None:
        return age > max(stale_after, 5.0), None  # being written right now, or garbage
    if info.get("host") == HOST and not _pid_alive(int(info.get("pid", -1))):
        return True, info
    return age > stale_after, info


class KeyLock:
    """A held lock; release it with :meth:`release` (or use as a context manager)."""

    def __init__(self, path: Path, nonce: str, heartbeat: float):
        self.path, self.nonce = path, nonce
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, args=(heartbeat,), daemon=True,
                                        name=f"lock-heartbeat-{path.name}")
        self._thread.start()

    def _beat(self, every: float) -> None:
        while not self._stop.wait(every):
            try:
                os.utime(self.path)
            except OSError:
                return

    def release(self) -> None:
        """Stop the heartbeat and remove the lock file (if it is still ours)."""
        self._stop.set()
        info = _read(self.path)
        if info is not None and info.get("nonce") == self.nonce:
            try:
                os.unlink(self.path)
            except FileNotFoundError:
                pass

    def __enter__(self) -> "KeyLock":
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _try_create(path: Path, heartbeat: float) -> KeyLock | None:
    """Create the lock complete or not at all: content goes to a temporary file that is hard-linked
    into place (``link`` fails when the lock exists, like ``O_EXCL``), so a ``kill -9`` never leaves an
    empty lock behind."""
    nonce = uuid.uuid4().hex
    content = json.dumps({"pid": os.getpid(), "host": HOST, "time": time.time(), "nonce": nonce}).encode()
    tmp = path.with_name(f".{path.name}.{nonce}.tmp")
    fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    try:
        os.write(fd, content)
        os.fsync(fd)
    finally:
        os.close(fd)
    try:
        os.link(tmp, path)
    except FileExistsError:
        return None
    except OSError:  # a filesystem without hard links: fall back to O_EXCL creation
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            return None
        try:
            os.write(fd, content)
            os.fsync(fd)
        finally:
            os.close(fd)
    finally:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
    return KeyLock(path, nonce, heartbeat)


def _break(path: Path, seen: dict | None, stale_after: float) -> None:
    guard = path.with_name(path.name + ".break")
    try:
        fd = os.open(guard, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        try:
            if time.time() - guard.stat().st_mtime > 30.0:
                os.unlink(guard)
        except FileNotFoundError:
            pass
        return
    os.close(fd)
    try:
        stale, info = lock_is_stale(path, stale_after)
        same = (info or {}).get("nonce") == (seen or {}).get("nonce")
        if stale and same:
            log.warning("breaking stale lock %s (held by pid %s on %s)", path.name,
                        (info or {}).get("pid"), (info or {}).get("host"))
            try:
                os.unlink(path)
            except FileNotFoundError:
                pass
    finally:
        try:
            os.unlink(guard)
        except FileNotFoundError:
            pass


def acquire(path: Path, done: Callable[[], T | None], *, stale_after: float = 60.0,
            heartbeat: float = 5.0, poll: float = 0.05, timeout: float | None = None,
            on_wait: Callable[[dict | None], None] | None = None) -> KeyLock | T:
    """Take the lock at ``path``, unless ``done()`` says the work was finished meanwhile.

    Parameters
    ----------
    path : Path
        Lock file.
    done : callable
        Called while waiting; a non-None result (e.g. the finished cache entry) is returned at once.
    stale_after, heartbeat, poll, timeout : float
        Seconds.

    Returns
    -------
    KeyLock or the result of ``done()``
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    waited = False
    delay = poll
    while True:
        lock = _try_create(path, heartbeat)
        if lock is not None:
            return lock
        result = done()
        if result is not None:
            return result
        stale, info = lock_is_stale(path, stale_after)
        if stale:
            _break(path, info, stale_after)
            continue
        if not waited:
            waited = True
            if on_wait is not None:
                on_wait(info)
        if timeout is not None and time.monotonic() - start > timeout:
            raise TimeoutError(f"lock {path} still held after {timeout:.0f} s by {info}; delete it if that "
                               f"process is gone")
        time.sleep(delay)
        delay = min(delay * 1.5, 0.5)
