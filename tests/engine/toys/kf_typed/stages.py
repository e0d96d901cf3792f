"""Typed toy stages: ``Values`` flow from ``typed/make`` to ``typed/double``; ``Labels`` do not fit it.

``CountedValues`` subclasses ``Values`` (a producer of a more specific view is accepted), and
``typed/untyped`` has plain-string ports (accepted on either side).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts.schema import ArtefactView, array, scalar
from keypose_flow.engine.stage import Port, Stage, param


@dataclass(kw_only=True)
class Values(ArtefactView):
    """Numbers (n,)."""

    artefact = "values"
    producers = "typed/make"
    values: np.ndarray = array(("n",), "float", "the numbers")


@dataclass(kw_only=True)
class CountedValues(Values):
    """Numbers (n,) and how many there are."""

    count: int = scalar("int", "n")


@dataclass(kw_only=True)
class Labels(ArtefactView):
    """Names (n,)."""

    artefact = "labels"
    producers = "typed/labels"
    labels: np.ndarray = array(("n",), "str", "the names")


@dataclass
class NParams:
    n: int = param(3, "length", low=1)
    gain: float = param(1.0, "factor", low=0, low_open=True, high=10)


class Make(Stage):
    """``values`` 0 … n−1."""

    kind, name, version = "typed", "make", "1"
    Params = NParams
    outputs = {"data": Port(Values, "values (n,)")}

    def run(self, inputs, params, ctx):
        return {"data": Values(values=np.arange(params.n, dtype=float)).to_artefact()}


class MakeCounted(Stage):
    """``values`` 0 … n−1 and ``count``."""

    kind, name, version = "typed", "make_counted", "1"
    Params = NParams
    outputs = {"data": Port(CountedValues)}

    def run(self, inputs, params, ctx):
        return {"data": CountedValues(values=np.arange(params.n, dtype=float), count=params.n).to_artefact()}


class MakeLabels(Stage):
    """``labels`` "0" … "n−1"."""

    kind, name, version = "typed", "labels", "1"
    Params = NParams
    outputs = {"names": Port(Labels, "labels (n,)")}

    def run(self, inputs, params, ctx):
        return {"names": Labels(labels=np.array([str(i) for i in range(params.n)])).to_artefact()}


@dataclass
class NoParams:
    pass


class Double(Stage):
    """Twice the values."""

    kind, name, version = "typed", "double", "1"
    Params = NoParams
    inputs = {"x": Port(Values, "values (n,)")}
    outputs = {"y": Port(Values, "values (n,)")}

    def run(self, inputs, params, ctx):
        x = self.input_view(inputs, "x")
        return {"y": Values(values=2 * x.values).to_artefact()}


class Untyped(Stage):
    """Passes its input through; plain-string ports."""

    kind, name, version = "typed", "untyped", "1"
    Params = NoParams
    inputs = {"x": "anything"}
    outputs = {"y": "the same"}

    def run(self, inputs, params, ctx):
        return {"y": dict(inputs["x"])}
