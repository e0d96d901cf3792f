"""The refiner stage empties the per-frame table stores when it ends, also when it raises (#18: the
tables must not stay in memory for the rest of a run)."""
import numpy as np
import pytest

from keypose_flow.refine import likelihood
from plugins.refiner.base import RefinerBase


def test_tables_released_when_the_stage_raises(monkeypatch):
    store = likelihood.FRAME_TABLES
    key = b"test-release-key"
    store.put(key, np.zeros(4))
    assert store.get(key) is not None

    def boom(self, inputs, params, ctx):
        raise RuntimeError("refinement failed")

    monkeypatch.setattr(RefinerBase, "_run", boom)
    with pytest.raises(RuntimeError, match="refinement failed"):
        RefinerBase.run(object.__new__(RefinerBase), {}, None, None)
    assert store.get(key) is None
