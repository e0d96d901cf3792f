"""Parameters with more than one default: core configs, the stages' Params, core keyword defaults.

    python tools/param_defaults.py          # prints one line per parameter with two or more defaults

A *core config* is a dataclass defined in ``keypose_flow`` (outside the engine and the CLI) whose fields
all have defaults. A parameter ``Config.name`` has its default there; it is *mirrored* by

- a field ``name`` of a stage's ``Params`` that is not the core field itself, in a plugin module that
  uses the config (the config is among the ``Params`` bases or is imported by the plugin's module);
- a keyword argument ``name`` of a public function (or method) of a core module that defines or
  imports the config (``def refine(..., maxfev=300)`` beside ``RefineSettings.maxfev``).

Every parameter whose mirrors carry a different default than the config is listed with each default
and where it is declared; the exit code is 1 when there is any (``tests/engine/test_conformance.py``
asserts the list is empty). Defaults compare by value (``0.5`` and ``0.5`` agree, ``nan`` agrees with
``nan``).
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import pkgutil
import sys
from dataclasses import dataclass
from typing import Any, Iterator

import keypose_flow

#: core packages that hold no algorithm configs
SKIP = ("keypose_flow.engine", "keypose_flow.commands", "keypose_flow.cli", "keypose_flow.__main__",
        "keypose_flow.params")


@dataclass(frozen=True)
class Default:
    """One declared default of a parameter."""

    value: Any
    where: str  # "module.Class.field" or "module.function(name=)"


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - arrays and odd objects: compare their reprs
        return repr(a) == repr(b)


def core_modules() -> Iterator[Any]:
    """Every importable module of the core (keypose_flow outside the engine and the CLI)."""
    yield keypose_flow
    for info in pkgutil.walk_packages(keypose_flow.__path__, "keypose_flow."):
        if info.name.startswith(SKIP):
            continue
        try:
            yield importlib.import_module(info.name)
        except Exception as e:  # noqa: BLE001 - report and go on
            print(f"warning: cannot import {info.name}: {type(e).__name__}: {e}", file=sys.stderr)


def is_config(cls: Any, module: Any) -> bool:
    """A dataclass defined in ``module`` whose fields (one or more) all have defaults."""
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls) and cls.__module__ == module.__name__):
        return False
    fields = dataclasses.fields(cls)
    return bool(fields) and all(_field_default(f) is not dataclasses.MISSING for f in fields)


def core_configs(modules: list[Any]) -> list[type]:
    """The core configs, each once."""
    out: dict[str, type] = {}
    for m in modules:
        for obj in vars(m).values():
            if is_config(obj, m):
                out[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return list(out.values())


def _uses(module: Any, cfg: type) -> bool:
    return any(v is cfg for v in vars(module).values())


def _function_defaults(module: Any) -> Iterator[tuple[str, str, Any]]:
    """(qualified function name, keyword, default) of the module's public functions and methods."""
    for name, obj in vars(module).items():
        if name.startswith("_"):
            continue
        funcs = []
        if inspect.isfunction(obj) and obj.__module__ == module.__name__:
            funcs.append((name, obj))
        elif isinstance(obj, type) and obj.__module__ == module.__name__:
            funcs += [(f"{name}.{k}", v) for k, v in vars(obj).items()
                      if inspect.isfunction(v) and not k.startswith("_")]
        for qual, fn in funcs:
            try:
                sig = inspect.signature(fn)
            except (TypeError, ValueError):
                continue
            for p in sig.parameters.values():
                if p.default is not inspect.Parameter.empty:
                    yield qual, p.name, p.default


def plugin_params() -> list[tuple[str, type, Any]]:
    """(plugin id, Params class, plugin module) of every registered stage."""
    from keypose_flow.engine.registry import Registry

    reg = Registry(entry_points=True)
    out = []
    for pid in reg.ids():
        cls = reg.get(pid)
        out.append((pid, cls.Params, sys.modules[cls.__module__]))
    return out


def collect() -> dict[str, list[Default]]:
    """Every core config parameter -> its defaults (the config's first), mirrors included."""
    modules = list(core_modules())
    configs = core_configs(modules)
    table: dict[str, list[Default]] = {}
    plugins = plugin_params()
    for cfg in configs:
        cfg_name = f"{cfg.__module__}.{cfg.__qualname__}"
        fields = {f.name: f for f in dataclasses.fields(cfg)}
        for n, f in fields.items():
            table[f"{cfg_name}.{n}"] = [Default(_field_default(f), f"{cfg_name}.{n}")]
        for pid, P, pmod in plugins:
            if P is cfg or not (cfg in P.__mro__ or _uses(pmod, cfg)):
                continue
            for pf in dataclasses.fields(P):
                if pf.name in fields and pf is not fields[pf.name]:
                    table[f"{cfg_name}.{pf.name}"].append(
                        Default(_field_default(pf), f"{pid} ({P.__module__}.{P.__qualname__}.{pf.name})"))
        for m in modules:
            if not (m.__name__ == cfg.__module__ or _uses(m, cfg)):
                continue
            for qual, kw, default in _function_defaults(m):
                if kw in fields:
                    table[f"{cfg_name}.{kw}"].append(Default(default, f"{m.__name__}.{qual}({kw}=)"))
    return table


def conflicts(table: dict[str, list[Default]] | None = None) -> dict[str, list[Default]]:
    """The parameters whose defaults are not all equal."""
    table = collect() if table is None else table
    return {k: v for k, v in table.items() if any(not _same(d.value, v[0].value) for d in v[1:])}


def main() -> int:
    bad = conflicts()
    for name, defaults in sorted(bad.items()):
        print(name)
        for d in defaults:
            print(f"    {d.value!r:>24}  {d.where}")
    print(f"{len(bad)} parameter(s) with more than one default")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
