"""The stage API: what a plugin declares and what it receives.

A stage is a class with class attributes ``kind``, ``name``, ``version``, ``Params`` (a dataclass whose
fields carry defaults and a ``doc`` in their metadata), ``inputs`` and ``outputs`` (port name -> doc),
and a method ``run(inputs, params, ctx) -> dict[output name, Artefact]``.

Stages are pure: they never open paths to write or touch h5py; the engine loads input artefacts from
the cache and saves what ``run`` returns. A stage that *reads* user files (a video, a mocap folder)
lists them in ``source_files(params)`` so the engine digests their content into the cache key.

An *artefact* is a nested ``dict`` whose leaves are numpy arrays (numeric, bool, or str dtype), python
scalars (int, float, bool), strings, or ``None``; nested dicts become HDF5 groups.

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass
... class P:
...     gain: float = param(2.0, "multiplier applied to x")
>>> class Scale(Stage):
...     kind, name, version = "toy", "scale", "1"
...     Params = P
...     inputs = {"x": "artefact with array 'values'"}
...     outputs = {"y": "artefact with array 'values'"}
...     def run(self, inputs, params, ctx):
...         return {"y": {"values": inputs["x"]["values"] * params.gain}}
"""
from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Iterable, Mapping

import numpy as np

from keypose_flow.params import param  # re-exported: the one way to declare a parameter

__all__ = ["Stage", "Context", "Diagnostic", "param", "Artefact"]

Artefact = dict[str, Any]


@dataclass(frozen=True)
class Diagnostic:
    """A warning a stage raises about its result (never a silent fallback).

    Attributes
    ----------
    code : str
        Short machine-readable tag, e.g. ``"few_detections"``, ``"chain_inliers_low"``.
    message : str
        What happened and what the user can do about it.
    details : dict
        JSON-serialisable numbers (frames, counts, thresholds).
    """

    code: str
    message: str
    details: Mapping[str, Any] = field(default_factory=dict)


class Context:
    """What the engine hands to ``Stage.run`` besides inputs and parameters.

    Attributes
    ----------
    stage_id : str
        The id of the stage in the pipeline.
    seed : int
        The stage's seed (its ``seed`` parameter if it has one, else 0).
    rng : numpy.random.Generator
        Seeded from ``seed``; the only source of randomness a stage may use.
    log : logging.Logger
        Logger named ``keypose_flow.stage.<stage_id>``.
    diagnostics : list of Diagnostic
        Filled by :meth:`warn`; stored with the artefact and summarised at the end of a run.
    """

    def __init__(self, stage_id: str = "stage", seed: int = 0,
                 progress_factory: Callable[..., Any] | None = None,
                 logger: logging.Logger | None = None):
        self.stage_id = stage_id
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.log = logger or logging.getLogger(f"keypose_flow.stage.{stage_id}")
        self.diagnostics: list[Diagnostic] = []
        self._progress_factory = progress_factory

    def progress(self, iterable: Iterable | None = None, total: int | None = None,
                 desc: str = "") -> Iterable:
        """Wrap an iterable with the run's progress reporter (tqdm on a terminal, log lines otherwise)."""
        if self._progress_factory is None:
            return iterable if iterable is not None else range(total or 0)
        return self._progress_factory(iterable, total=total, desc=desc or self.stage_id)

    def warn(self, code: str, message: str, **details: Any) -> None:
        """Record a diagnostic and log it as a warning."""
        self.diagnostics.append(Diagnostic(code, message, dict(details)))
        self.log.warning("[%s] %s: %s", self.stage_id, code, message)


class Stage:
    """Base class of every plugin. Subclasses set the class attributes and implement :meth:`run`."""

    kind: ClassVar[str]
    name: ClassVar[str]
    version: ClassVar[str]
    Params: ClassVar[type]
    inputs: ClassVar[dict[str, str]] = {}
    outputs: ClassVar[dict[str, str]] = {}
    #: input ports that may be left unconnected (``run`` then gets no key for them)
    optional_inputs: ClassVar[frozenset[str]] = frozenset()

    @classmethod
    def plugin_id(cls) -> str:
        """``"KIND/NAME"``, as written after ``uses:`` in pipeline YAML."""
        return f"{cls.kind}/{cls.name}"

    def source_files(self, params: Any) -> list[str]:
        """Paths of user files (or folders) this stage reads; their content enters the cache key."""
        return []

    def run(self, inputs: dict[str, Artefact], params: Any, ctx: Context) -> dict[str, Artefact]:
        raise NotImplementedError


def param_fields(params_cls: type) -> list[dataclasses.Field]:
    """The dataclass fields of a ``Params`` class (helper for the registry and the CLI)."""
    return list(dataclasses.fields(params_cls))
