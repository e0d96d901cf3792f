"""The stage API: what a plugin declares and what it receives.

A stage is a class with class attributes ``kind``, ``name``, ``version``, ``Params`` (a dataclass whose
fields carry defaults and a ``doc`` in their metadata), ``inputs`` and ``outputs`` (port name -> doc),
and a method ``run(inputs, params, ctx) -> dict[output name, Artefact]``.

Stages are pure: they never open paths to write or touch h5py; the engine loads input artefacts from
the cache and saves what ``run`` returns. A stage that *reads* user files (a video, a mocap folder)
lists them in ``source_files(params)`` so the engine digests their content into the cache key.

An *artefact* is a nested ``dict`` whose leaves are numpy arrays (numeric, bool, or str dtype), python
scalars (int, float, bool), strings, or ``None``; nested dicts become HDF5 groups. A leaf may also be a
lazy array (:class:`LazyArray`, read from disk in chunks, or the :class:`ArraySpool` that
:meth:`Context.allocate` gives for an array too large to hold: a long clip's frames); the engine stores
it block by block, and consumers receive arrays of that size as :class:`LazyArray`.

A port's doc may be a :class:`Port`, which also names the artefact *view* flowing through it (a class
with ``from_artefact(dict)``, e.g. ``keypose_flow.artefacts.Scene``): ``resolve`` then rejects a pipeline
whose producer and consumer declare different views, before anything runs, and
:meth:`Stage.input_view` hands ``run`` the validated view. Plain-string ports stay untyped.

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

from .arrays import ArraySpool, LazyArray, is_lazy, iter_blocks, lazy_bytes

__all__ = ["Stage", "Context", "Diagnostic", "param", "Artefact", "Port", "port_view", "LazyArray",
           "ArraySpool", "is_lazy", "iter_blocks"]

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


class Port(str):
    """A port's doc that also declares the artefact view of the port.

    A ``str`` (so the registry, ``keypose-flow plugins`` and third-party code treat it as the doc it
    always was) with a ``view`` attribute.

    Parameters
    ----------
    view : type
        A class with a ``from_artefact(artefact, where=...)`` classmethod (the views of
        ``keypose_flow.artefacts``, ``MotionModel``, ``TemplateBank``).
    doc : str, optional
        What the stage reads from / writes to the port (default: the view's first docstring line).

    Examples
    --------
    >>> class Values:
    ...     @classmethod
    ...     def from_artefact(cls, art, where=""):
    ...         return cls()
    >>> p = Port(Values, "values (n,)")
    >>> p, p.view.__name__
    ('values (n,)', 'Values')
    """

    view: type

    def __new__(cls, view: type, doc: str = "") -> "Port":
        if not (isinstance(view, type) and callable(getattr(view, "from_artefact", None))):
            raise TypeError(f"Port(view, doc): view must be a class with a from_artefact classmethod "
                            f"(e.g. keypose_flow.artefacts.Scene), got {view!r}")
        if not doc:
            doc = (view.__doc__ or view.__name__).strip().splitlines()[0]
        obj = super().__new__(cls, doc)
        obj.view = view
        return obj

    def __getnewargs__(self) -> tuple:
        return (self.view, str(self))

    def __repr__(self) -> str:
        return f"Port({self.view.__name__}, {str(self)!r})"


def port_view(doc: Any) -> type | None:
    """The view a port declares (``Port.view``), or None for a plain-string port."""
    return getattr(doc, "view", None) if isinstance(doc, Port) else None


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
                 logger: logging.Logger | None = None, scratch_dir: str | None = None):
        self.stage_id = stage_id
        #: folder of the spools of :meth:`allocate` (the runner's: removed once the entry is written)
        self.scratch_dir = scratch_dir
        self._n_spools = 0
        self._spools: list = []
        self._spool_file: Any = None
        self._spool_path: str | None = None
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

    def allocate(self, shape: tuple, dtype: Any, fill: Any = 0) -> Any:
        """An array to fill frame by frame and return as (part of) an output.

        Below :func:`~keypose_flow.engine.arrays.lazy_bytes` bytes (``$KEYPOSE_FLOW_LAZY_MB``, 64 MB
        by default) an ndarray filled with ``fill``; above it an :class:`ArraySpool`, written in
        chunks to a scratch file (fill it in order along axis 0), so a long clip never sits in memory.

        Parameters
        ----------
        shape : tuple of int
            (T, ...): axis 0 is the one filled in order.
        dtype : numpy dtype
        fill : scalar
            Value of the elements never written.
        """
        shape = tuple(int(x) for x in shape)
        dt = np.dtype(dtype)
        nbytes = dt.itemsize * int(np.prod(shape, dtype=np.int64))
        if len(shape) < 3 or nbytes < lazy_bytes() or nbytes == 0:
            return np.full(shape, fill, dt)
        import os
        from .arrays import scratch_dir
        if self.scratch_dir is None:
            self.scratch_dir = scratch_dir()
        if self._spool_file is None:
            import h5py
            os.makedirs(self.scratch_dir, exist_ok=True)
            self._spool_path = os.path.abspath(os.path.join(self.scratch_dir, "spools.h5"))
            self._spool_file = h5py.File(self._spool_path, "w")
        self._n_spools += 1
        sp = ArraySpool(self._spool_path, shape, dt, fill, file=self._spool_file,
                        name=f"__kf_spool_{self._n_spools}__")
        self._spools.append(sp)
        return sp

    @property
    def spool_path(self) -> str | None:
        """The scratch file of :meth:`allocate`'s spools (None when none was made)."""
        return self._spool_path

    def close_spools(self) -> None:
        """Finish every spool and close their scratch file (the runner does it when ``run`` returns;
        their data stays readable through the lazy arrays)."""
        for sp in self._spools:
            sp.finish()
        if self._spool_file is not None and self._spool_file.id.valid:
            self._spool_file.close()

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

    @classmethod
    def input_view(cls, inputs: Mapping[str, Any], port: str) -> Any:
        """The artefact on input ``port`` as the view its :class:`Port` declares (validated).

        Returns the plain artefact for an untyped port, and None for an optional port left unconnected.

        Raises
        ------
        ValueError
            (the view's error, e.g. ``keypose_flow.artefacts.ArtefactError``) naming this stage, the
            port and the offending field when the artefact does not match the view.
        KeyError
            When ``port`` is not one of the stage's inputs.
        """
        if port not in cls.inputs:
            raise KeyError(f"{cls.plugin_id()}: no input port {port!r} (its ports: {', '.join(cls.inputs)})")
        art = inputs.get(port)
        view = port_view(cls.inputs[port])
        if art is None or view is None:
            return art
        return view.from_artefact(art, where=f"{cls.plugin_id()}: input {port!r}")


def param_fields(params_cls: type) -> list[dataclasses.Field]:
    """The dataclass fields of a ``Params`` class (helper for the registry and the CLI)."""
    return list(dataclasses.fields(params_cls))
