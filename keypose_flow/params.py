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
...     sigma: float = param(1.5, "Gaussian standard deviation, pixels", low=0, low_open=True)
...     border: str = param("reflect", "how the image is extended", choices=("reflect", "constant"))
...     radius: int = param(3, "kernel half-width, pixels", low=1)
>>> BlurConfig().sigma
1.5
"""
from __future__ import annotations

from dataclasses import MISSING, dataclass, field
from typing import Any, Callable, Iterable

__all__ = ["param", "Bounds", "out_of_bounds"]


def param(default: Any = MISSING, doc: str = "", *, choices: Iterable[Any] | None = None,
          factory: Callable[[], Any] | None = None, low: float | None = None, high: float | None = None,
          low_open: bool = False, high_open: bool = False) -> Any:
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
    low, high : float, optional
        Bounds of a number (of every number of a list): ``low <= value <= high``; the engine rejects a
        value outside them when it validates the pipeline (exit 2, naming the parameter).
    low_open, high_open : bool
        Make a bound strict (``low < value``), e.g. ``param(25.0, "frames per second", low=0,
        low_open=True)``.

    Returns
    -------
    dataclasses.Field
        With ``metadata = {"doc": doc[, "choices": tuple(choices)][, "bounds": Bounds]}``.
    """
    meta: dict[str, Any] = {"doc": doc}
    if choices is not None:
        meta["choices"] = tuple(choices)
    if low is not None or high is not None:
        meta["bounds"] = Bounds(low, high, low_open, high_open)
    elif low_open or high_open:
        raise ValueError("param(): low_open / high_open need low / high")
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Bounds:
    """The range of a numeric parameter (see :func:`param`)."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def contains(self, value: float) -> bool:
        """Whether ``value`` (a number) lies in the range; NaN never does."""
        if value != value:  # NaN
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        if self.high is not None and (value >= self.high if self.high_open else value > self.high):
            return False
        return True

    def describe(self) -> str:
        """``"> 0"``, ``">= 1"``, ``"in [0, 1]"``, ``"in (0, 1]"``."""
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{self.low:g}, {self.high:g}{')' if self.high_open else ']'}"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low:g}"
        return f"{'<' if self.high_open else '<='} {self.high:g}"


def out_of_bounds(config: Any) -> list[str]:
    """What lies outside its declared bounds in a config dataclass instance (empty when nothing does).

    For core code that builds a config without the engine (which checks the same bounds when it
    validates a pipeline), e.g. ``SynthConfig.resolved``.
    """
    from dataclasses import fields

    out = []
    for f in fields(config):
        b = f.metadata.get("bounds")
        if b is None:
            continue
        v = getattr(config, f.name)
        items = v if isinstance(v, (list, tuple)) else [v]
        for x in items:
            if isinstance(x, (int, float)) and not isinstance(x, bool) and not b.contains(x):
                out.append(f"{f.name} = {v!r} must be {b.describe()}")
                break
    return out
