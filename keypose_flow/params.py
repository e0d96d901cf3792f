"""Declaring parameters: one ``dataclasses.field`` per parameter, its doc and constraints in the metadata.

This module is core (stdlib only), so a core config dataclass — ``ChainParams``, ``ViterbiParams``,
``SynthConfig`` … — can *be* a stage's ``Params``: the engine reads the same metadata
(``keypose_flow.engine.params`` validates values against it, ``keypose-flow plugins`` prints the docs).
A plugin subclasses a core config only to add fields of its own (an output folder, a seed), never to
re-declare one (``tests/engine/test_conformance.py`` fails if it does).

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass
... class BlurConfig:
...     sigma: float = param(1.5, "Gaussian standard deviation, pixels")
...     border: str = param("reflect", "how the image is extended", choices=("reflect", "constant"))
>>> BlurConfig().sigma
1.5
"""
from __future__ import annotations

from dataclasses import MISSING, field
from typing import Any, Callable, Iterable

__all__ = ["param"]


def param(default: Any = MISSING, doc: str = "", *, choices: Iterable[Any] | None = None,
          factory: Callable[[], Any] | None = None) -> Any:
    """Declare one parameter of a config / ``Params`` dataclass.

    Parameters
    ----------
    default : any
        Default value (immutable). Use ``factory`` for lists and dicts.
    doc : str
        One-line description shown by ``keypose-flow plugins``; say the unit. Keep measurements out of
        it (they belong in the docs, with the command that produced them).
    choices : iterable, optional
        Allowed values; the engine rejects others when it validates the pipeline.
    factory : callable, optional
        Builds a mutable default.

    Returns
    -------
    dataclasses.Field
        With ``metadata = {"doc": doc[, "choices": tuple(choices)]}``.
    """
    meta: dict[str, Any] = {"doc": doc}
    if choices is not None:
        meta["choices"] = tuple(choices)
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)
