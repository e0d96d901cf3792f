"""Per-key lock files: ``O_EXCL`` creation, pid + host inside, heartbeat, stale locks broken.

A lock is stale when its holder is a dead process on this host, or when its heartbeat (the file's
mtime, refreshed every ``heartbeat`` seconds while held) is older than ``stale_after`` seconds (a
holder on another host, or a reused pid). Breaking a stale lock is itself guarded by an ``O_EXCL``
``.break`` file and a re-read of the lock's nonce, so two waiters never both break and steal it.

A lock file appears complete or not at all (its content is written to a temporary file that is
hard-linked into place), so an empty or unreadable lock is debris: stale after 2 s. Temporary files
are named ``...-PID@HOST.tmp``, so the next run (:func:`clean_lock_dir`) removes those of dead processes.

The heartbeat tells when something is wrong: a waiter warns when the holder is alive but has not
beaten for three periods (stopped with SIGSTOP, or hung) and again when it breaks such a lock; a holder
whose lock was broken while it was stopped warns when it resumes (the key may then be computed twice;
both writers write the same entry, atomically).
"""
from __future__ import annotations

import json
import logging
import os
import socket
import stat
import threading
import time
import uuid
from pathlib import Path
from typing import Callable, TypeVar

__all__ = ["KeyLock", "acquire", "try_acquire", "lock_is_stale", "clean_lock_dir", "pid_alive", "HOST",
           "debris_name", "debris_owner"]

log = logging.getLogger(__name__)
HOST = socket.gethostname()
T = TypeVar("T")
#: an unreadable (empty, garbage) lock older than this is debris, seconds
GARBAGE_AFTER = 2.0


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host."""
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid < 1 << 31
    return True


_pid_alive = pid_alive


def debris_name(prefix: str, what: str) -> str:
    """A temporary name that says who made it: ``PREFIX-WHAT-NONCE-PID@HOST`` (see :func:`debris_owner`)."""
    return f"{prefix}-{what}-{uuid.uuid4().hex[:8]}-{os.getpid()}@{HOST}"


def debris_owner(name: str) -> tuple[int, str] | None:
    """(pid, host) of a name made by :func:`debris_name` (a ``.tmp`` suffix allowed), else None."""
    base = name[:-4] if name.endswith(".tmp") else name
    head, at, host = base.rpartition("@")
    if not at:
        return None
    _, dash, pid = head.rpartition("-")
    return (int(pid), host) if dash and pid.isdigit() and len(pid) < 12 else None


def _read(path: Path) -> dict | None:
    """The lock's content when it is a small regular file holding a JSON object, else None."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            return None
        info = json.loads(os.read(fd, 4096).decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    finally:
        os.close(fd)
    if not isinstance(info, dict) or not isinstance(info.get("pid"), int) or not isinstance(info.get("host"), str):
        return None
    return info


def lock_is_stale(path: Path, stale_after: float) -> tuple[bool, dict | None]:
    """(stale?, lock content) of an existing lock file."""
    info = _read(path)
    try:
        age = time.time() - os.lstat(path).st_mtime
    except FileNotFoundError:
        return False, None
    if info is None:
        return age > GARBAGE_AFTER, None  # written atomically: unreadable means garbage
    if info.get("host") == HOST and not pid_alive(info["pid"]):
        return True, info
    return age > stale_after, info


class KeyLock:
    """A held lock; release it with :meth:`release` (or use as a context manager)."""

    def __init__(self, path: Path, nonce: str, heartbeat: float):
        self.path, self.nonce = path, nonce
        #: set when the heartbeat found the lock taken over (this process was stopped too long)
        self.lost = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._beat, args=(heartbeat,), daemon=True,
                                        name=f"lock-heartbeat-{path.name}")
        self._thread.start()

    def _beat(self, every: float) -> None:
        last = time.monotonic()
        while not self._stop.wait(every):
            now = time.monotonic()
            info = _read(self.path)
            if info is None or info.get("nonce") != self.nonce:
                self.lost = True
                log.warning("lock %s was broken while this process did not beat for %.0f s (stopped, e.g. "
                            "SIGSTOP, or suspended); another process may compute the same key (both write "
                            "the same entry atomically)", self.path.name, now - last)
                return
            try:
                os.utime(self.path)
            except OSError:
                return
            last = now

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
    tmp = path.with_name(f".{path.name}.{nonce[:12]}-{os.getpid()}@{HOST}.tmp")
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
            if info is not None and info.get("host") == HOST and pid_alive(info["pid"]):
                try:
                    silent = time.time() - os.lstat(path).st_mtime
                except OSError:
                    silent = float("nan")
                log.warning("breaking lock %s of live pid %s: no heartbeat for %.0f s (stopped, e.g. SIGSTOP, "
                            "or hung); this key is computed here and may be computed twice", path.name,
                            info["pid"], silent)
            else:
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
    warned = False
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
        if not warned and info is not None:
            try:
                silent = time.time() - os.lstat(path).st_mtime
            except OSError:
                silent = 0.0
            if silent > 3 * heartbeat + 1.0:
                warned = True
                log.warning("lock %s: its holder (pid %s on %s) has not refreshed its heartbeat for %.0f s "
                            "(stopped, e.g. SIGSTOP, or hung); the lock is broken after %.0f s without one",
                            path.name, info.get("pid"), info.get("host"), silent, stale_after)
        if timeout is not None and time.monotonic() - start > timeout:
            raise TimeoutError(f"lock {path} still held after {timeout:.0f} s by {info}; delete it if that "
                               f"process is gone")
        time.sleep(delay)
        delay = min(delay * 1.5, 0.5)


def try_acquire(path: Path, *, stale_after: float = 60.0, heartbeat: float = 5.0) -> KeyLock | None:
    """Take the lock at ``path`` now, breaking it when stale, or return None when a live holder has it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):
        lock = _try_create(path, heartbeat)
        if lock is not None:
            return lock
        stale, info = lock_is_stale(path, stale_after)
        if not stale:
            return None
        _break(path, info, stale_after)
    return None


def clean_lock_dir(folder: Path, stale_after: float = 60.0) -> int:
    """Remove stale locks (dead holders, no heartbeat for ``stale_after`` s, unreadable debris), the
    temporary files of dead processes and old ``.break`` guards in ``folder``; returns how many."""
    n = 0
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return 0
    now = time.time()
    for e in entries:
        p = Path(e.path)
        try:
            age = now - e.stat(follow_symlinks=False).st_mtime
        except OSError:
            continue
        try:
            if e.name.endswith(".lock"):
                stale, info = lock_is_stale(p, stale_after)
                if stale:
                    _break(p, info, stale_after)
                    n += not os.path.lexists(p)
            elif e.name.endswith(".tmp"):
                owner = debris_owner(e.name)
                if (owner is not None and owner[1] == HOST and not pid_alive(owner[0])) or \
                        (owner is None and age > stale_after) or age > 86400:
                    os.unlink(p)
                    n += 1
            elif e.name.endswith(".break") and age > 30.0:
                os.unlink(p)
                n += 1
        except FileNotFoundError:
            continue
    return n
