"""Safe YAML loading with YAML 1.2 core-schema scalars.

PyYAML resolves plain scalars by YAML 1.1, where ``07_03`` is the octal integer 451, ``1:30`` is the
sexagesimal 90 and ``yes``/``off`` are booleans. Pipeline files name CMU trials (``07_03``) and parameters
(``refine.mode=off``), so the engine reads YAML with the 1.2 core schema instead: integers are
``[-+]?[0-9]+`` (or ``0o``/``0x`` forms), booleans only ``true``/``false``; everything else that is not a
float or null stays a string. The loader is still PyYAML's safe constructor (no python objects).
"""
from __future__ import annotations

import re

import yaml

from .. import textio

__all__ = ["Loader", "safe_load"]

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class Loader(_BASE):  # type: ignore[misc, valid-type]
    """Safe loader (libyaml when available) with YAML 1.2 core-schema int/bool/float resolution."""


Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag not in ("tag:yaml.org,2002:int", "tag:yaml.org,2002:bool",
                                                 "tag:yaml.org,2002:float")]
    for k, v in _BASE.yaml_implicit_resolvers.items()
}
for _tag, _rx, _first in (("tag:yaml.org,2002:bool", _BOOL, "tTfF"),
                          ("tag:yaml.org,2002:int", _INT, "-+0123456789"),
                          ("tag:yaml.org,2002:float", _FLOAT, "-+0123456789.")):
    Loader.add_implicit_resolver(_tag, _rx, list(_first))


def _construct_int(loader: yaml.SafeLoader, node: yaml.Node) -> int:
    text = loader.construct_scalar(node)
    return int(text, 0) if text[:2] in ("0o", "0x") else int(text)


def _construct_bool(loader: yaml.SafeLoader, node: yaml.Node) -> bool:
    return loader.construct_scalar(node).lower() == "true"


Loader.add_constructor("tag:yaml.org,2002:int", _construct_int)
Loader.add_constructor("tag:yaml.org,2002:bool", _construct_bool)


def safe_load(text: str, path: str | None = None, **bounds: int):
    """``yaml.safe_load`` with :class:`Loader` (YAML 1.2 core scalars), bounded: alias expansion, nesting
    and document count are limited (:func:`keypose_flow.textio.load_yaml`).

    Raises
    ------
    keypose_flow.textio.InputError
        Syntax errors (a ``yaml.YAMLError`` is not raised), YAML bombs, several documents.
    """
    return textio.load_yaml(text, path, Loader, **bounds)
