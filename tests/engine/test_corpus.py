"""The bad-input corpus (tests/engine/bad_inputs/corpus.py) as tests: every case ends cleanly.

``python tests/engine/bad_inputs/corpus.py`` runs the same cases and prints a tally.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "bad_inputs"))
import corpus  # noqa: E402

CASES = corpus.all_cases()


def test_the_corpus_has_at_least_250_cases():
    assert len(CASES) >= 250
    groups = {c.name.split("/")[0] for c in CASES}
    assert {"bad_yaml", "encoding", "bomb", "cache", "bundle", "mocap", "cli"} <= groups


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_ends_cleanly(case, tmp_path):
    o = corpus.run_case(case, tmp_path / "case")
    assert o.clean, f"{case.name}: {'; '.join(o.problems)}\n{o.output[-1500:]}"
