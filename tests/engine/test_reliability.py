"""The short form of benchmarks/reliability.py: a few random SIGKILLs during runs and during gc."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "reliability.py"


@pytest.mark.slow
def test_random_kills_leave_nothing_corrupt_and_no_debris(tmp_path):
    spec = importlib.util.spec_from_file_location("kf_reliability", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["kf_reliability"] = mod
    spec.loader.exec_module(mod)
    c = mod.measure(runs=3, gcs=2, seed=1, mb=1.0, work=tmp_path, quiet=True)
    assert c["kills_run"] == 3 and c["kills_gc"] == 2 and c["reruns"] == 5
    assert (c["failed_reruns"], c["corrupt_served"], c["verify_bad"], c["leftovers"]) == (0, 0, 0, 0), c["examples"]
