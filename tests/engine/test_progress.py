"""Progress: tqdm on a terminal, periodic log lines otherwise."""
from __future__ import annotations

import io
import logging

from keypose_flow.engine.progress import LogProgress, make_progress_factory
from keypose_flow.engine.stage import Context


class FakeTTY(io.StringIO):
    def isatty(self):
        return True


def test_log_lines_when_not_a_terminal(caplog):
    factory = make_progress_factory(io.StringIO(), interval=0.0)
    with caplog.at_level(logging.INFO, logger="keypose_flow.progress"):
        items = list(Context("st", progress_factory=factory).progress(range(5), desc="frames"))
    assert items == list(range(5))
    assert isinstance(factory(range(2)), LogProgress)
    assert "frames 3/5 (60%)" in caplog.text and "frames done: 5 items" in caplog.text


def test_tqdm_on_a_terminal():
    stream = FakeTTY()
    factory = make_progress_factory(stream)
    assert list(factory(range(3), desc="work")) == [0, 1, 2]
    assert "work" in stream.getvalue()


def test_total_without_iterable():
    assert list(LogProgress(None, total=3)) == [0, 1, 2]
