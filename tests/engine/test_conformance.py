"""Conformance of every registered stage (bundled or installed) with the stage API."""
from __future__ import annotations

import dataclasses

import pytest

from keypose_flow.engine.params import build_params, params_to_dict
from keypose_flow.engine.registry import Registry
from keypose_flow.engine.hashing import canonical_json

REGISTRY = Registry(entry_points=True)
IDS = REGISTRY.ids()


def test_no_broken_plugins():
    assert not REGISTRY.broken, "\n".join(f"{b.what} [{b.origin}]: {b.error}" for b in REGISTRY.broken)


@pytest.mark.parametrize("plugin_id", IDS)
def test_stage_defaults_validate_and_serialise(plugin_id):
    cls = REGISTRY.get(plugin_id)
    params, problems = build_params(cls.Params, {})
    assert not problems
    canonical_json(params_to_dict(params))  # JSON-able: it enters the cache key
    for f in dataclasses.fields(cls.Params):
        assert f.metadata.get("doc"), f"{plugin_id}: parameter {f.name} has no doc"
    assert cls.outputs and all(isinstance(d, str) and d for d in cls.outputs.values())
    assert set(cls.optional_inputs) <= set(cls.inputs)
