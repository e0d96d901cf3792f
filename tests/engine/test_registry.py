"""Plugin registration: validation errors name the plugin; broken plugins warn, discovery survives."""
from __future__ import annotations

import logging
import sys
import textwrap
from dataclasses import dataclass
from types import SimpleNamespace

import pytest

from keypose_flow.engine.errors import PluginValidationError
from keypose_flow.engine.registry import Registry, validate_stage_class
from keypose_flow.engine.stage import Stage, param


@dataclass
class GoodParams:
    k: int = param(1, "a knob")


def make(**attrs):
    base = dict(kind="t", name="good", version="1", Params=GoodParams, inputs={"x": "in"}, outputs={"y": "out"},
                run=lambda self, inputs, params, ctx: {"y": {}})
    base.update(attrs)
    base = {k: v for k, v in base.items() if v is not ...}
    return type("Plug", (Stage,), base)


def test_a_valid_stage_passes():
    validate_stage_class(make())


@dataclass
class NoDefault:
    k: int = param(doc="no default")


@dataclass
class NoDoc:
    k: int = 3


@dataclass
class BadType:
    k: set = param(frozenset(), "a set")


@dataclass
class BadDefault:
    k: int = param("three", "int with a str default")


@dataclass
class BadChoice:
    k: str = param("c", "choice", choices=["a", "b"])


class NotDataclass:
    k = 1


@pytest.mark.parametrize("attrs,match", [
    (dict(kind=...), "missing class attribute 'kind'"),
    (dict(name=""), "missing class attribute 'name'"),
    (dict(name="a/b"), "must match"),
    (dict(version=...), "missing or non-string 'version'"),
    (dict(version=1), "non-string 'version'"),
    (dict(Params=...), "missing 'Params'"),
    (dict(Params=NotDataclass), "Params must be a dataclass"),
    (dict(Params=NoDefault), "parameter 'k' has no default"),
    (dict(Params=NoDoc), "parameter 'k' has no doc"),
    (dict(Params=BadType), "unsupported type"),
    (dict(Params=BadDefault), "default of 'k'"),
    (dict(Params=BadChoice), "not among its choices"),
    (dict(inputs=["x"]), "inputs must be a dict"),
    (dict(outputs={}), "declares no outputs"),
    (dict(outputs={"bad name": "x"}), "must be an identifier"),
    (dict(optional_inputs=frozenset({"zz"})), r"optional_inputs \['zz'\] are not declared"),
    (dict(run=...), "does not override run"),
])
def test_invalid_stages_raise_naming_the_plugin(attrs, match):
    cls = make(**attrs)
    with pytest.raises(PluginValidationError, match=match) as ei:
        validate_stage_class(cls)
    assert "Plug" in str(ei.value) and ei.value.plugin is cls


def _write(tmp_path, name, files):
    pkg = tmp_path / name
    pkg.mkdir()
    for fname, text in files.items():
        (pkg / fname).write_text(textwrap.dedent(text))
    return pkg


GOOD = """
from dataclasses import dataclass
from keypose_flow.engine.stage import Stage, param

@dataclass
class P:
    k: int = param(1, "k")

class Good(Stage):
    kind, name, version = "ext", "good", "1"
    Params = P
    outputs = {"y": "out"}
    def run(self, inputs, params, ctx):
        return {"y": {"k": params.k}}
"""


def test_broken_modules_warn_and_discovery_goes_on(tmp_path, caplog):
    pkg = _write(tmp_path, "kf_ext_broken", {
        "__init__.py": "", "good.py": GOOD,
        "syntax.py": "def (:\n", "raises.py": "raise RuntimeError('boom at import')\n",
        "exits.py": "import sys\nsys.exit(3)\n",
        "invalid.py": GOOD.replace('"good"', '"invalid"').replace("    def run", "    def runn"),
    })
    reg = Registry(entry_points=False)
    with caplog.at_level(logging.WARNING):
        assert reg.load_paths([pkg]) == []
    assert "ext/good" in reg.ids() and "ext/invalid" not in reg.ids()
    broken = {b.what.split(".")[-1].split(":")[0]: b.error for b in reg.broken}
    assert set(broken) == {"syntax", "raises", "exits", "kf_ext_broken"} or \
        {"syntax", "raises", "exits"} <= set(broken)
    assert "boom at import" in broken["raises"] and "SystemExit" in broken["exits"]
    assert any("does not override run" in b.error for b in reg.broken)
    assert "broken plugin" in caplog.text


def test_entry_points_name_classes_or_packages(tmp_path, monkeypatch):
    pkg = _write(tmp_path, "kf_ext_ep", {"__init__.py": "", "sub.py": GOOD,
                                         "single.py": GOOD.replace('"good"', '"single"')})
    monkeypatch.syspath_prepend(str(tmp_path))
    eps = [SimpleNamespace(name="pkg", value="kf_ext_ep", attr=None, module="kf_ext_ep"),
           SimpleNamespace(name="cls", value="kf_ext_ep.single:Good", attr="Good", module="kf_ext_ep.single",
                           load=lambda: __import__("kf_ext_ep.single", fromlist=["Good"]).Good),
           SimpleNamespace(name="missing", value="kf_no_such_pkg", attr=None, module="kf_no_such_pkg")]
    import importlib.metadata
    monkeypatch.setattr(importlib.metadata, "entry_points", lambda group: eps if group == "keypose_flow.stages"
                        else [])
    reg = Registry()
    assert {"ext/good", "ext/single"} <= set(reg.ids())
    assert any(b.what == "kf_no_such_pkg" for b in reg.broken)
    assert "kf_ext_ep" in reg.first_party
    assert pkg.is_dir()


def test_the_index_makes_import_lazy(tmp_path):
    pkg = _write(tmp_path, "kf_ext_lazy", {"__init__.py": "", "mod.py": GOOD})
    index: dict = {}
    reg = Registry(entry_points=False, index=index)
    reg.load_paths([pkg])
    assert "kf_ext_lazy.mod" not in index  # plugin_paths are imported only when needed
    reg.ids()
    assert "kf_ext_lazy.mod" in index and index["kf_ext_lazy.mod"]["stages"] == [["ext", "good", "Good"]]
    del sys.modules["kf_ext_lazy.mod"]
    reg2 = Registry(entry_points=False, index=index)
    reg2.load_paths([pkg])
    assert "ext/good" in reg2.ids() and "kf_ext_lazy.mod" not in sys.modules  # known, not imported
    assert reg2.get("ext/good").name == "good" and "kf_ext_lazy.mod" in sys.modules


def test_unknown_plugin_suggests_close_names():
    reg = Registry(entry_points=False)
    reg.register(make(name="chamfer", kind="detector"))
    with pytest.raises(KeyError, match="did you mean detector/chamfer"):
        reg.get("detector/chamfr")


def test_bundled_plugins_are_discovered_through_the_entry_point():
    """The installed distribution's entry point reaches keypose_flow_plugins (whatever stages exist now)."""
    import importlib.metadata
    eps = importlib.metadata.entry_points(group="keypose_flow.stages")
    assert any(ep.value == "keypose_flow_plugins" for ep in eps)
    reg = Registry()
    reg.discover()
    assert "keypose_flow_plugins" in reg.first_party
    assert all(r.module.startswith("keypose_flow_plugins") for r in reg.records.values())
