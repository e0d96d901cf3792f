"""Progress reporters for ``Context.progress``: tqdm on a terminal, periodic log lines otherwise."""
from __future__ import annotations

import logging
import sys
import time
from typing import Any, Callable, Iterable, Iterator

__all__ = ["make_progress_factory", "LogProgress"]

log = logging.getLogger("keypose_flow.progress")


class LogProgress:
    """Iterate and log ``desc i/total (pct) elapsed`` at most every ``interval`` seconds."""

    def __init__(self, iterable: Iterable | None, total: int | None = None, desc: str = "",
                 interval: float = 10.0):
        if iterable is None:
            iterable = range(total or 0)
        if total is None:
            try:
                total = len(iterable)  # type: ignore[arg-type]
            except TypeError:
                total = None
        self.iterable, self.total, self.desc, self.interval = iterable, total, desc, interval

    def __iter__(self) -> Iterator:
        t0 = last = time.monotonic()
        i = 0
        for i, item in enumerate(self.iterable, 1):
            yield item
            now = time.monotonic()
            if now - last >= self.interval:
                last = now
                pct = f" ({100.0 * i / self.total:.0f}%)" if self.total else ""
                log.info("%s %d/%s%s %.0f s", self.desc, i, self.total if self.total else "?", pct, now - t0)
        if time.monotonic() - t0 >= self.interval:
            log.info("%s done: %d items in %.0f s", self.desc, i, time.monotonic() - t0)

    def __len__(self) -> int:
        return self.total or 0


def make_progress_factory(stream: Any = None, interval: float = 10.0) -> Callable[..., Iterable]:
    """A factory ``(iterable, total=, desc=) -> iterable``: tqdm when ``stream`` is a TTY, else log lines."""
    stream = stream if stream is not None else sys.stderr
    tty = hasattr(stream, "isatty") and stream.isatty()

    def factory(iterable: Iterable | None = None, total: int | None = None, desc: str = "") -> Iterable:
        if tty:
            from tqdm import tqdm
            return tqdm(iterable if iterable is not None else range(total or 0), total=total, desc=desc,
                        leave=False, file=stream, dynamic_ncols=True)
        return LogProgress(iterable, total, desc, interval)

    return factory
