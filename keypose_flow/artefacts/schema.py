"""The machinery behind the typed artefact views: field declarations, validation, conversion.

A view is a ``@dataclass(kw_only=True)`` subclass of :class:`ArtefactView` whose fields are declared
with :func:`array`, :func:`scalar` or :func:`nested`. Each declaration carries the dtype, the shape
(symbolic dimensions such as ``"T"`` must agree across the fields of one artefact) and a doc; optional
fields default to ``None``. ``from_artefact`` checks a plain dict against the declarations and converts
it (integer arrays to int64, real arrays to float64 — no copy when the dtype already matches), keeping
undeclared keys in ``extras``; ``to_artefact`` gives the dict back.

This module is core: stdlib and numpy only.
"""
from __future__ import annotations

import dataclasses
import numbers
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping

import numpy as np

__all__ = ["ArtefactError", "ArtefactView", "FieldSpec", "array", "scalar", "nested", "is_lazy"]

#: dtype names a field may declare
DTYPES = ("float", "int", "bool", "str", "uint8")


class ArtefactError(ValueError):
    """An artefact does not match its view.

    Attributes
    ----------
    artefact : str
        The view's artefact name (``"scene"``, ``"track"`` …).
    field : str or None
        The offending field (``None`` when the artefact as a whole is wrong).
    """

    def __init__(self, artefact: str, field_name: str | None, problem: str, fix: str = "", where: str = ""):
        self.artefact, self.field, self.problem, self.fix = artefact, field_name, problem, fix
        head = f"{where}: " if where else ""
        what = f"{artefact} artefact" + (f", field {field_name!r}" if field_name else "")
        super().__init__(f"{head}{what}: {problem}" + (f"; {fix}" if fix else ""))


@dataclass(frozen=True)
class FieldSpec:
    """What one field of a view holds.

    Attributes
    ----------
    kind : {"array", "scalar", "nested"}
    dtype : str
        One of :data:`DTYPES` (arrays, scalars); unused for nested views.
    shape : tuple or None
        Arrays: one entry per axis, an int (fixed length), a str (a symbolic dimension shared by the
        artefact's fields) or None (any length).
    doc : str
    optional : bool
    view : type or None
        Nested views: the :class:`ArtefactView` subclass of the group.
    """

    kind: str
    dtype: str = ""
    shape: tuple | None = None
    doc: str = ""
    optional: bool = False
    view: type | None = None

    def describe(self) -> str:
        """``"ndarray (T, 3, 3) float"``, ``"int"``, ``"group (GroundTruth)"``."""
        if self.kind == "array":
            dims = ", ".join("any" if d is None else str(d) for d in self.shape or ())
            return f"ndarray ({dims}{',' if len(self.shape or ()) == 1 else ''}) {self.dtype}"
        if self.kind == "nested":
            return f"group ({self.view.__name__})"
        return self.dtype


def _declare(spec: FieldSpec) -> Any:
    meta = {"artefact": spec}
    return field(default=None, metadata=meta) if spec.optional else field(metadata=meta)


def array(shape: tuple, dtype: str, doc: str, *, optional: bool = False) -> Any:
    """Declare an array field, e.g. ``H_ground: np.ndarray = array(("T", 3, 3), "float", "...")``."""
    if dtype not in DTYPES:
        raise ValueError(f"array(): dtype must be one of {DTYPES}, got {dtype!r}")
    return _declare(FieldSpec("array", dtype, tuple(shape), doc, optional))


def scalar(dtype: str, doc: str, *, optional: bool = False) -> Any:
    """Declare a scalar field (``float``, ``int``, ``bool`` or ``str``)."""
    if dtype not in ("float", "int", "bool", "str"):
        raise ValueError(f"scalar(): dtype must be float, int, bool or str, got {dtype!r}")
    return _declare(FieldSpec("scalar", dtype, None, doc, optional))


def nested(view: type, doc: str, *, optional: bool = True) -> Any:
    """Declare a group holding another view (its symbolic dimensions are shared with the parent's)."""
    return _declare(FieldSpec("nested", "", None, doc, optional, view))


# ---------------------------------------------------------------------------- conversion
def _kind_name(a: np.ndarray) -> str:
    return {"f": "float", "i": "int", "u": "unsigned int", "b": "bool", "U": "str", "S": "bytes",
            "O": "object", "c": "complex"}.get(a.dtype.kind, str(a.dtype))


_LAZY_KEEPS = {"uint8": "u1", "bool": "b1", "float": "f8", "int": "i8"}


def is_lazy(a: Any) -> bool:
    """An array read from disk in chunks (the engine's ``LazyArray``/``ArraySpool``, by duck typing:
    ``shape``, ``dtype`` and ``iter_chunks``) rather than an ndarray."""
    return not isinstance(a, np.ndarray) and hasattr(a, "iter_chunks") and hasattr(a, "shape") \
        and hasattr(a, "dtype")


def _convert_array(value: Any, dtype: str) -> tuple[np.ndarray | None, str]:
    """(converted array, "") or (None, what was found). A lazy array of the field's exact dtype is kept
    lazy (a long clip's frames are read frame by frame by their consumers, never whole)."""
    if is_lazy(value) and np.dtype(value.dtype).str[1:] == _LAZY_KEEPS.get(dtype):
        return value, ""
    a = np.asarray(value)
    k = a.dtype.kind
    if dtype == "float":
        if k in "fiu":
            return a.astype(np.float64, copy=False), ""
    elif dtype == "int":
        if k in "iu":
            return a.astype(np.int64, copy=False), ""
        if a.size == 0 and k in "fb":          # an empty list reads as float64
            return a.astype(np.int64), ""
    elif dtype == "bool":
        if k == "b":
            return a, ""
        if a.size == 0 and k in "fiu":
            return a.astype(bool), ""
    elif dtype == "uint8":
        if a.dtype == np.uint8:
            return a, ""
    elif dtype == "str":
        if k == "U":
            return a, ""
        if k == "O" and all(isinstance(x, str) for x in a.reshape(-1)):
            return a.astype(str), ""
        if a.size == 0:
            return a.astype(str), ""
    return None, f"{_kind_name(a)} ({a.dtype})"


def _convert_scalar(value: Any, dtype: str) -> tuple[Any, str]:
    v = value
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v.item()
    elif isinstance(v, np.generic):
        v = v.item()
    if dtype == "bool":
        if isinstance(v, bool):
            return v, ""
    elif dtype == "int":
        if isinstance(v, numbers.Integral) and not isinstance(v, bool):
            return int(v), ""
    elif dtype == "float":
        if isinstance(v, numbers.Real) and not isinstance(v, bool):
            return float(v), ""
    elif dtype == "str":
        if isinstance(v, str):
            return str(v), ""
        if isinstance(v, bytes):
            return v.decode("utf-8"), ""
    return None, f"{type(value).__name__} {value!r}"[:80]


def _check_shape(a: np.ndarray, shape: tuple, dims: dict[str, tuple[int, str]], name: str
                 ) -> str | None:
    """Bind symbolic dimensions; a message when ``a`` does not fit ``shape``."""
    want = "(" + ", ".join("any" if d is None else str(d) for d in shape) + ("," if len(shape) == 1 else "") + ")"
    if a.ndim != len(shape):
        return f"expected shape {want}, got {a.shape} ({a.ndim} axes instead of {len(shape)})"
    for axis, (d, n) in enumerate(zip(shape, a.shape)):
        if d is None:
            continue
        if isinstance(d, int):
            if n != d:
                return f"expected shape {want}, got {a.shape} (axis {axis} must be {d})"
            continue
        if d in dims and dims[d][0] != n:
            return (f"expected shape {want} with {d} = {dims[d][0]} (from {dims[d][1]!r}), got {a.shape}")
        dims.setdefault(d, (n, name))
    return None


# ---------------------------------------------------------------------------- the base class
@dataclass(kw_only=True)
class ArtefactView:
    """Base of the typed views; subclasses set ``artefact`` (its name in the contracts) and ``producers``.

    Attributes
    ----------
    extras : dict
        Keys of the artefact that the view does not declare (a plugin's own additions, the engine's
        ``diagnostics``); given back unchanged by :meth:`to_artefact`.
    """

    #: name of the artefact in docs/ARCHITECTURE.md "Artefact contracts"
    artefact: ClassVar[str] = "artefact"
    #: what produces it, for the fix of an error message
    producers: ClassVar[str] = ""

    extras: dict = field(default_factory=dict)

    # -- declarations
    @classmethod
    def field_specs(cls) -> dict[str, FieldSpec]:
        """Declared fields (name -> :class:`FieldSpec`), in declaration order."""
        return {f.name: f.metadata["artefact"] for f in dataclasses.fields(cls) if "artefact" in f.metadata}

    @classmethod
    def describe(cls) -> str:
        """One line per field: name, type, shape, doc (for docs and error messages)."""
        return "\n".join(f"{n}{' (optional)' if s.optional else ''}: {s.describe()} -- {s.doc}"
                         for n, s in cls.field_specs().items())

    # -- reading
    @classmethod
    def from_artefact(cls, art: Mapping[str, Any], where: str = "", *, _dims: dict | None = None):
        """Check a plain artefact dict against the view and wrap it.

        Parameters
        ----------
        art : mapping
            The artefact as a stage receives it (numpy arrays, python scalars, nested dicts).
        where : str, optional
            Who reads it (e.g. ``"linker/viterbi: input 'scene'"``), prefixed to error messages.

        Raises
        ------
        ArtefactError
            Naming the artefact, the field, what was expected and what was found, and which stages
            produce the artefact.
        """
        if isinstance(art, cls):
            return art
        if not isinstance(art, Mapping):
            raise ArtefactError(cls.artefact, None, f"expected a mapping of fields, got "
                                f"{type(art).__name__}", cls._fix(), where)
        dims: dict[str, tuple[int, str]] = {} if _dims is None else _dims
        specs = cls.field_specs()
        values: dict[str, Any] = {}
        for name, spec in specs.items():
            if name not in art or art[name] is None:
                if spec.optional:
                    continue
                raise ArtefactError(cls.artefact, name, f"missing (expected {spec.describe()}: {spec.doc})",
                                    cls._fix(), where)
            values[name] = cls._read_field(name, spec, art[name], dims, where)
        extras = {k: v for k, v in art.items() if k not in specs}
        obj = cls(**values, extras=extras)
        problem = obj._check()
        if problem:
            name, msg = problem
            raise ArtefactError(cls.artefact, name, msg, cls._fix(), where)
        return obj

    @classmethod
    def _read_field(cls, name: str, spec: FieldSpec, value: Any, dims: dict, where: str) -> Any:
        if spec.kind == "nested":
            try:
                return spec.view.from_artefact(value, _dims=dims)
            except ArtefactError as e:
                inner = f"{name}.{e.field}" if e.field else name
                raise ArtefactError(cls.artefact, inner, e.problem, cls._fix(), where) from None
        if spec.kind == "scalar":
            v, found = _convert_scalar(value, spec.dtype)
            if found:
                raise ArtefactError(cls.artefact, name, f"expected a {spec.dtype} scalar, got {found}",
                                    cls._fix(), where)
            return v
        a, found = _convert_array(value, spec.dtype)
        if a is None:
            raise ArtefactError(cls.artefact, name, f"expected {spec.describe()}, got {found}",
                                cls._fix(), where)
        msg = _check_shape(a, spec.shape, dims, name)
        if msg:
            raise ArtefactError(cls.artefact, name, msg, cls._fix(), where)
        return a

    @classmethod
    def _fix(cls) -> str:
        return f"connect the output of {cls.producers}" if cls.producers else ""

    def _check(self) -> tuple[str, str] | None:
        """Checks across fields beyond dtypes and shapes: ``(field, problem)`` or None."""
        return None

    # -- writing
    def to_artefact(self) -> dict[str, Any]:
        """The plain artefact dict: declared fields (optional ones left out when None), then extras."""
        out: dict[str, Any] = {}
        for name, spec in self.field_specs().items():
            v = getattr(self, name)
            if v is None:
                continue
            out[name] = v.to_artefact() if spec.kind == "nested" else v
        for k, v in self.extras.items():
            out.setdefault(k, v)
        return out
