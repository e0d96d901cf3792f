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


# ---------------------------------------------------------------------------- one source of truth
def core_configs_of(params_cls: type) -> list[type]:
    """A Params class's *core configs*: its dataclass bases defined in keypose_flow (the core), itself
    included when it is one (``Params = ViterbiParams``)."""
    return [b for b in params_cls.__mro__ if dataclasses.is_dataclass(b)
            and b.__module__.startswith("keypose_flow.") and not b.__module__.startswith("keypose_flow.engine")]


def redeclared(params_cls: type) -> dict[str, list[str]]:
    """Fields that a plugin-defined class in the MRO declares again although a core config has them
    (``{class: [field, ...]}``; empty when the plugin only adds fields of its own)."""
    core = {f.name for c in core_configs_of(params_cls) for f in dataclasses.fields(c)}
    out = {}
    for b in params_cls.__mro__:
        if b in core_configs_of(params_cls) or not dataclasses.is_dataclass(b):
            continue
        clash = sorted(set(b.__dict__.get("__annotations__", {})) & core)
        if clash:
            out[f"{b.__module__}.{b.__qualname__}"] = clash
    return out


@pytest.mark.parametrize("plugin_id", IDS)
def test_params_do_not_redeclare_their_core_config(plugin_id):
    """A stage's Params is its core config, or subclasses it to add fields of its own (issue 14)."""
    P = REGISTRY.get(plugin_id).Params
    assert not redeclared(P), (f"{plugin_id}: {redeclared(P)} re-declare fields of the core config(s) "
                               f"{[c.__name__ for c in core_configs_of(P)]}; delete them (one default each)")


def test_redeclaration_is_detected():
    from keypose_flow.linking import ViterbiParams
    from keypose_flow.params import param

    @dataclasses.dataclass
    class Mirror(ViterbiParams):
        cycle_frames: float = param(28.0, "Nc")
        own: int = param(1, "a field of the plugin's own")

    assert list(redeclared(Mirror).values()) == [["cycle_frames"]]


def test_no_parameter_has_two_defaults():
    """tools/param_defaults.py: core configs, stage Params and core keyword defaults agree."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
    try:
        import param_defaults
    finally:
        sys.path.pop(0)
    table = param_defaults.collect()
    # the listing sees mirrors: BankConfig.n_scales is mirrored by template_sizes(n_scales=7)
    assert len(table["keypose_flow.detect.templates.BankConfig.n_scales"]) >= 2
    assert "keypose_flow.linking.viterbi.ViterbiParams.cycle_frames" in table
    fake = {"C.x": [param_defaults.Default(1.0, "C.x"), param_defaults.Default(2.0, "f(x=)")],
            "C.y": [param_defaults.Default(float("nan"), "C.y"), param_defaults.Default(float("nan"), "g(y=)")]}
    assert list(param_defaults.conflicts(fake)) == ["C.x"]
    bad = param_defaults.conflicts(table)
    assert not bad, "parameters with more than one default:\n" + "\n".join(
        f"{k}: " + ", ".join(f"{d.value!r} ({d.where})" for d in v) for k, v in bad.items())
