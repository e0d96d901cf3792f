"""Typed stage parameters: schema checks at registration, value checks when a pipeline is validated.

Supported annotations: ``int``, ``float``, ``bool``, ``str``, ``list[X]``, ``tuple[X, ...]``,
``dict[str, X]``, ``Optional[X]`` / ``X | None``, ``Literal[...]``, ``Any``; plus ``choices`` and
``bounds`` (``low`` / ``high``) in the field metadata (see :func:`keypose_flow.params.param`).
"""
from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from typing import Any, Literal, Union

__all__ = ["param_types", "check_value", "build_params", "params_to_dict", "type_name",
           "schema_problems", "close_matches", "bounds_problem"]

_MISSING = dataclasses.MISSING


def close_matches(word: str, candidates: list[str] | tuple[str, ...], n: int = 3, cutoff: float = 0.5
                  ) -> list[str]:
    """Closest names (difflib), for "did you mean" hints."""
    return difflib.get_close_matches(word, list(candidates), n=n, cutoff=cutoff)


def param_types(params_cls: type) -> dict[str, Any]:
    """Resolved annotations of a ``Params`` dataclass (string annotations evaluated)."""
    return typing.get_type_hints(params_cls)


def _is_union(tp: Any) -> bool:
    return typing.get_origin(tp) in (Union, types.UnionType)


def type_name(tp: Any) -> str:
    """Readable name of an annotation: ``int``, ``list[float]``, ``'a' | 'b'``, ``int | None``."""
    if tp is Any:
        return "any"
    if isinstance(tp, type) and typing.get_origin(tp) is None:
        return tp.__name__
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in args)
    if _is_union(tp):
        return " | ".join(type_name(a) for a in args)
    if origin in (list, tuple, dict):
        return f"{origin.__name__}[{', '.join('...' if a is Ellipsis else type_name(a) for a in args)}]"
    return str(tp)


def _supported(tp: Any) -> bool:
    if tp in (int, float, bool, str, list, dict, tuple) or tp is Any or tp is type(None):
        return True
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        return all(isinstance(a, (int, float, bool, str)) or a is None for a in args)
    if _is_union(tp):
        return all(_supported(a) for a in args)
    if origin is list:
        return len(args) == 1 and _supported(args[0])
    if origin is tuple:
        return all(a is Ellipsis or _supported(a) for a in args)
    if origin is dict:
        return len(args) == 2 and args[0] is str and _supported(args[1])
    return False


def check_value(value: Any, tp: Any, where: str = "value") -> tuple[Any, str | None]:
    """Check (and lightly coerce) one value against an annotation.

    Returns
    -------
    (value, error)
        The coerced value (ints accepted for floats, lists for tuples) and ``None``, or the input and
        a message saying what was expected.
    """
    if tp is Any:
        return value, None
    if tp is type(None):
        return (None, None) if value is None else (value, f"{where}: expected null, got {value!r}")
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is Literal:
        for a in args:
            if value == a and type(value) is type(a):
                return value, None
        return value, f"{where}: expected one of {', '.join(repr(a) for a in args)}, got {value!r}"
    if _is_union(tp):
        errors = []
        for a in args:
            v, err = check_value(value, a, where)
            if err is None:
                return v, None
            errors.append(type_name(a))
        return value, f"{where}: expected {type_name(tp)}, got {value!r} ({type(value).__name__})"
    if tp is bool:
        if isinstance(value, bool):
            return value, None
        return value, f"{where}: expected true or false, got {value!r} ({type(value).__name__})"
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value, None
        if isinstance(value, float) and value.is_integer():
            return value, f"{where}: expected an integer, got {value!r} (write it without the '.0')"
        return value, f"{where}: expected an integer, got {value!r} ({type(value).__name__})"
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value), None
        return value, f"{where}: expected a number, got {value!r} ({type(value).__name__})"
    if tp is str:
        if isinstance(value, str):
            return value, None
        return value, f"{where}: expected a string, got {value!r} ({type(value).__name__}); quote it"
    if tp in (list, tuple) or origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            return value, f"{where}: expected a list, got {value!r} ({type(value).__name__})"
        out = []
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(args) != len(value):
                return value, f"{where}: expected a list of {len(args)} items, got {len(value)}"
            item_types = list(args)
        else:
            item_types = [args[0] if args else Any] * len(value)
        for i, (item, itp) in enumerate(zip(value, item_types)):
            v, err = check_value(item, itp, f"{where}[{i}]")
            if err:
                return value, err
            out.append(v)
        return (tuple(out) if (tp is tuple or origin is tuple) else out), None
    if tp is dict or origin is dict:
        if not isinstance(value, dict):
            return value, f"{where}: expected a mapping, got {value!r} ({type(value).__name__})"
        vt = args[1] if args else Any
        out_d = {}
        for k, item in value.items():
            if not isinstance(k, str):
                return value, f"{where}: keys must be strings, got {k!r}"
            v, err = check_value(item, vt, f"{where}.{k}")
            if err:
                return value, err
            out_d[k] = v
        return out_d, None
    return value, f"{where}: unsupported parameter type {type_name(tp)}"


def _numbers(value: Any) -> list[float]:
    """The numbers of a value (itself, or the items of a list / tuple), for the bounds check."""
    items = value if isinstance(value, (list, tuple)) else [value]
    return [v for v in items if isinstance(v, (int, float)) and not isinstance(v, bool)]


def bounds_problem(f: dataclasses.Field, value: Any) -> str | None:
    """A message when ``value`` lies outside the ``bounds`` of field ``f`` (None when inside or unbounded)."""
    b = f.metadata.get("bounds")
    if b is None:
        return None
    bad = [v for v in _numbers(value) if not b.contains(v)]
    if not bad:
        return None
    what = f"{value!r}" if not isinstance(value, (list, tuple)) else f"{value!r} (item {bad[0]!r})"
    return f"parameter {f.name!r} = {what} is out of range: it must be {b.describe()}"


def schema_problems(params_cls: Any) -> list[str]:
    """What is wrong with a ``Params`` class (empty when it is a valid schema)."""
    if not (isinstance(params_cls, type) and dataclasses.is_dataclass(params_cls)):
        return [f"Params must be a dataclass (decorate it with @dataclass), got {params_cls!r}"]
    problems = []
    try:
        hints = param_types(params_cls)
    except Exception as e:  # noqa: BLE001 - any failure to resolve annotations is a schema error
        return [f"Params annotations cannot be resolved: {type(e).__name__}: {e}"]
    for f in dataclasses.fields(params_cls):
        tp = hints.get(f.name, Any)
        if f.default is _MISSING and f.default_factory is _MISSING:
            problems.append(f"parameter {f.name!r} has no default; use param(DEFAULT, \"doc\")")
            continue
        if not f.metadata.get("doc"):
            problems.append(f"parameter {f.name!r} has no doc; declare it with param(default, \"what, unit\")")
        if not _supported(tp):
            problems.append(f"parameter {f.name!r} has unsupported type {type_name(tp)}; use int, float, "
                            f"bool, str, list[...], dict[str, ...], Optional[...] or Literal[...]")
            continue
        default = f.default if f.default is not _MISSING else f.default_factory()
        _, err = check_value(default, tp, f"default of {f.name!r}")
        if err:
            problems.append(err)
        choices = f.metadata.get("choices")
        if choices is not None and default not in choices:
            problems.append(f"default of {f.name!r} ({default!r}) is not among its choices {list(choices)}")
        bounds = f.metadata.get("bounds")
        if bounds is not None and not hasattr(bounds, "contains"):
            problems.append(f"parameter {f.name!r}: bounds must come from param(low=..., high=...)")
        elif bounds_problem(f, default):
            problems.append(f"default of {f.name!r}: {bounds_problem(f, default)}")
    return problems


def build_params(params_cls: type, raw: dict[str, Any]) -> tuple[Any, list[tuple[str | None, str, str]]]:
    """Validate raw values and build the ``Params`` instance.

    Returns
    -------
    (params or None, problems)
        ``problems`` is a list of ``(parameter name or None, message, fix)``.
    """
    hints = param_types(params_cls)
    fields = {f.name: f for f in dataclasses.fields(params_cls)}
    problems: list[tuple[str | None, str, str]] = []
    values: dict[str, Any] = {}
    for k, v in raw.items():
        if k not in fields:
            near = close_matches(str(k), list(fields))
            fix = f"did you mean {' or '.join(repr(n) for n in near)}?" if near else \
                f"known parameters: {', '.join(fields) or '(none)'}"
            problems.append((None, f"unknown parameter {k!r}", fix))
            continue
        f = fields[k]
        cv, err = check_value(v, hints.get(k, Any), f"parameter {k!r}")
        if err:
            problems.append((k, err, f"see `keypose-flow plugins` for the type and doc of {k!r}"))
            continue
        choices = f.metadata.get("choices")
        if choices is not None and cv not in choices:
            problems.append((k, f"parameter {k!r} = {cv!r} is not one of {list(choices)}",
                             f"use one of {', '.join(repr(c) for c in choices)}"))
            continue
        out_of_range = bounds_problem(f, cv)
        if out_of_range:
            default = f.default if f.default is not _MISSING else f.default_factory()
            problems.append((k, out_of_range, f"use a value {f.metadata['bounds'].describe()} (default "
                                              f"{default!r})"))
            continue
        values[k] = cv
    if problems:
        return None, problems
    return params_cls(**values), []


def params_to_dict(params: Any) -> dict[str, Any]:
    """Resolved parameters as a JSON-ready dict (tuples become lists)."""
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
