"""The plugin registry: entry-point discovery, ``plugin_paths`` loading, validation, lazy import.

Discovery walks the ``keypose_flow.stages`` entry points. An entry point names a ``Stage`` subclass
(``pkg.mod:Class``) or a module/package; a package is walked (without importing anything but the
modules themselves) and every ``Stage`` subclass defined in it with ``kind`` and ``name`` set is
registered. A module whose import fails, or a stage class that breaks the stage API, is recorded as
*broken* with a warning; discovery goes on.

Import is lazy: an optional index (``{module: file stamp, stages}``, kept by the cache in
``.memo/plugins.json``) lets the registry know which module defines which ``KIND/NAME`` without
importing it; the module is imported when the stage is first needed.

Trust: the index is a cache, never a reason to import a module. A module is only ever imported
because an installed distribution's entry point names it (the memoised list of entry points is
checked against each distribution's ``entry_points.txt`` before it is used) or because a pipeline's
``plugin_paths`` names its folder. ``plugin_paths`` folders are *appended* to ``sys.path`` (a
``csv.py`` there cannot shadow the standard library or an installed package: such a module is
reported as broken), and they are imported only when a stage's ``uses:`` names a plugin that the
installed packages do not provide (or when every plugin is listed, ``keypose-flow plugins``).
"""
from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import pkgutil
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from .errors import PluginValidationError
from .params import close_matches, schema_problems
from .stage import Stage

__all__ = ["Registry", "PluginRecord", "BrokenPlugin", "validate_stage_class", "ENTRY_POINT_GROUP"]

log = logging.getLogger(__name__)

ENTRY_POINT_GROUP = "keypose_flow.stages"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]*$")
_PORT_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def validate_stage_class(cls: Any) -> None:
    """Check a class against the stage API.

    Raises
    ------
    PluginValidationError
        Naming the plugin, listing every problem found.
    """
    if not (isinstance(cls, type) and issubclass(cls, Stage)):
        raise PluginValidationError(cls if isinstance(cls, type) else repr(cls),
                                    "is not a subclass of keypose_flow.engine.stage.Stage")
    problems: list[str] = []
    for attr in ("kind", "name"):
        v = getattr(cls, attr, None)
        if not isinstance(v, str) or not v:
            problems.append(f"missing class attribute {attr!r} (a non-empty str)")
        elif not _NAME_RE.match(v):
            problems.append(f"{attr} = {v!r} must match {_NAME_RE.pattern} (letters, digits, _ and -)")
    v = getattr(cls, "version", None)
    if not isinstance(v, str) or not v:
        problems.append(f"missing or non-string 'version' (found {v!r}); write version = \"1\" and bump it "
                        f"when the output changes for the same inputs")
    if "Params" not in dir(cls) or not isinstance(getattr(cls, "Params", None), type):
        problems.append("missing 'Params' (a @dataclass of param(default, \"doc\") fields; may be empty)")
    else:
        problems.extend(schema_problems(cls.Params))
    for attr in ("inputs", "outputs"):
        ports = getattr(cls, attr, None)
        if not isinstance(ports, dict):
            problems.append(f"{attr} must be a dict port name -> doc, got {type(ports).__name__}")
            continue
        for k, d in ports.items():
            if not isinstance(k, str) or not _PORT_RE.match(k):
                problems.append(f"{attr} name {k!r} must be an identifier ({_PORT_RE.pattern})")
            if not isinstance(d, str):
                problems.append(f"{attr}[{k!r}] must be a doc string, got {type(d).__name__}")
    if isinstance(getattr(cls, "outputs", None), dict) and not cls.outputs:
        problems.append("declares no outputs; a stage must produce at least one artefact")
    opt = getattr(cls, "optional_inputs", frozenset())
    if isinstance(getattr(cls, "inputs", None), dict):
        extra = set(opt) - set(cls.inputs)
        if extra:
            problems.append(f"optional_inputs {sorted(extra)} are not declared in inputs")
    if getattr(cls, "run", None) is Stage.run or not callable(getattr(cls, "run", None)):
        problems.append("does not override run(self, inputs, params, ctx)")
    if problems:
        raise PluginValidationError(cls, "; ".join(problems))


class _MemoEntryPoint:
    """An entry point recalled from the index (same attributes as importlib.metadata.EntryPoint)."""

    def __init__(self, name: str, value: str):
        self.name, self.value = name, value
        self.module, _, attr = value.partition(":")
        self.module = self.module.strip()
        self.attr = attr.strip() or None

    def load(self) -> Any:
        obj: Any = importlib.import_module(self.module)
        for part in (self.attr or "").split("."):
            if part:
                obj = getattr(obj, part)
        return obj


def _ep_file(ep: Any) -> str:
    """The ``entry_points.txt`` that declares an entry point (absolute; "" when unknown)."""
    base = getattr(getattr(ep, "dist", None), "_path", None)
    return str((Path(base) / "entry_points.txt").resolve()) if base is not None else ""


def _memo_eps_genuine(eps: Any) -> bool:
    """True when every memoised entry point is declared, as recorded, by the ``entry_points.txt`` of a
    distribution installed in a folder on ``sys.path`` (a forged memo is then ignored: nothing it names
    is imported)."""
    import configparser
    if not isinstance(eps, list):
        return False
    roots = {Path(p or ".").resolve() for p in sys.path}
    parsed: dict[str, configparser.ConfigParser] = {}
    for e in eps:
        if not (isinstance(e, list) and len(e) == 3 and all(isinstance(x, str) for x in e)):
            return False
        name, value, file = e
        f = Path(file)
        if not file or f.name != "entry_points.txt" or not f.is_absolute() or f.parent.parent not in roots:
            return False
        if file not in parsed:
            cp = configparser.ConfigParser(interpolation=None, delimiters=("=",))
            cp.optionxform = str  # type: ignore[assignment, method-assign]
            try:
                if not f.is_file() or f.stat().st_size > 1 << 20:
                    return False
                cp.read_string(f.read_text(encoding="utf-8"))
            except (OSError, ValueError, configparser.Error):
                return False
            parsed[file] = cp
        cp = parsed[file]
        if not cp.has_option(ENTRY_POINT_GROUP, name) or cp.get(ENTRY_POINT_GROUP, name).strip() != value:
            return False
    return True


@dataclass
class PluginRecord:
    """One registered stage: where it lives and (once imported) its class."""

    plugin_id: str
    module: str
    qualname: str
    origin: str
    cls: type | None = None


@dataclass
class BrokenPlugin:
    """A module or class that could not be registered."""

    what: str
    origin: str
    error: str


@dataclass
class _Index:
    data: dict = field(default_factory=dict)
    dirty: bool = False


class Registry:
    """Stages by ``KIND/NAME``.

    Parameters
    ----------
    entry_points : bool, optional
        Discover the ``keypose_flow.stages`` entry points. Default: yes, unless the environment variable
        ``KEYPOSE_FLOW_ENTRY_POINTS=0`` asks to use only ``plugin_paths`` (isolated tests).
    index : dict, optional
        Module index for lazy import (see module docstring); updated in place.
    """

    def __init__(self, entry_points: bool | None = None, index: dict | None = None):
        if entry_points is None:
            entry_points = os.environ.get("KEYPOSE_FLOW_ENTRY_POINTS", "1").strip().lower() not in ("0", "no", "false")
        self.records: dict[str, PluginRecord] = {}
        self.broken: list[BrokenPlugin] = []
        self.first_party: set[str] = set()
        self._index = _Index(index if index is not None else {})
        self._loaded_paths: set[str] = set()
        #: plugin_paths modules not imported yet: (folder, module name, origin)
        self._pending: list[tuple[Path, str, str]] = []
        self._use_eps = entry_points
        self._discovered = False
        self._discovering = False

    # ------------------------------------------------------------------ discovery
    @property
    def index_dirty(self) -> bool:
        return self._index.dirty

    @property
    def index(self) -> dict:
        return self._index.data

    def discover(self) -> "Registry":
        """Walk the entry points once (idempotent)."""
        if self._discovered or not self._use_eps:
            self._discovered = True
            return self
        self._discovered = True
        try:
            eps = self._entry_points()
        except Exception as e:  # noqa: BLE001 - a broken environment must not kill the CLI
            self._broken(ENTRY_POINT_GROUP, "entry points", f"{type(e).__name__}: {e}")
            return self
        n_before = len(self.broken)
        self._discovering = True
        try:
            self._discover_eps(eps)
        finally:
            self._discovering = False
        new = self.broken[n_before:]
        if new:
            log.warning("%d broken plugin module(s) skipped: %s (first error: %s); details: "
                        "`keypose-flow plugins`", len(new), ", ".join(b.what for b in new), new[0].error)
        return self

    def _entry_points(self) -> list:
        """The group's entry points, memoised in the index while the environment is unchanged."""
        from .keys import environment_stamp
        stamp = environment_stamp()
        rec = self._index.data.get("__entry_points__")
        if rec is not None and rec.get("stamp") == stamp and _memo_eps_genuine(rec.get("eps")):
            return [_MemoEntryPoint(n, v) for n, v, _ in rec["eps"]]
        import importlib.metadata
        eps = list(importlib.metadata.entry_points(group=ENTRY_POINT_GROUP))
        self._index.data["__entry_points__"] = {"stamp": stamp, "eps": [[e.name, e.value, _ep_file(e)]
                                                                        for e in eps]}
        self._index.dirty = True
        return eps

    def _discover_eps(self, eps: Any) -> None:
        for ep in sorted(eps, key=lambda e: e.name):
            origin = f"entry point {ep.name!r} ({ep.value})"
            if ep.attr:
                try:
                    obj = ep.load()
                except Exception as e:  # noqa: BLE001
                    self._broken(ep.value, origin, f"{type(e).__name__}: {e}")
                    continue
                self.first_party.add(ep.module.split(".")[0])
                self._add_class(obj, origin)
            else:
                self.first_party.add(ep.value.split(".")[0])
                self._walk_module(ep.value, origin)

    def load_paths(self, paths: Iterable[str | os.PathLike], base_dir: str | os.PathLike = ".") -> list[str]:
        """Load plugin modules/folders by path (``plugin_paths`` of a pipeline).

        A ``.py`` file is imported by its stem; a package folder (with ``__init__.py``) is walked; a
        plain folder contributes every module and package directly inside it. Their top-level names
        count as first-party for code fingerprints.

        The modules are not imported here: they are imported when a plugin id is looked up that the
        installed packages do not provide, or when every id is listed (:meth:`load_pending`).

        Returns
        -------
        list of str
            Problems (path does not exist, not a .py file); import errors become broken plugins instead.
        """
        problems = []
        for p in paths:
            path = Path(base_dir, p).resolve()
            key = str(path)
            if key in self._loaded_paths:
                continue
            if not path.exists():
                problems.append(f"plugin path {str(p)!r} does not exist (resolved to {path})")
                continue
            origin = f"plugin_paths {str(p)!r}"
            if path.is_file():
                if path.suffix != ".py":
                    problems.append(f"plugin path {str(p)!r} is a file but not a .py module")
                    continue
                self._pending.append((path.parent, path.stem, origin))
            elif path.is_dir() and (path / "__init__.py").is_file():
                self._pending.append((path.parent, path.name, origin))
            elif path.is_dir():
                for info in sorted(pkgutil.iter_modules([str(path)]), key=lambda i: i.name):
                    self._pending.append((path, info.name, origin))
            else:
                problems.append(f"plugin path {str(p)!r} is neither a .py file nor a folder")
                continue
            self._loaded_paths.add(key)
        for _, modname, _ in self._pending:
            self.first_party.add(modname)
        return problems

    def load_pending(self) -> None:
        """Import the ``plugin_paths`` modules registered by :meth:`load_paths` (once)."""
        pending, self._pending = self._pending, []
        for folder, modname, origin in pending:
            self._import_by_path(folder, modname, origin)

    def _import_by_path(self, folder: Path, modname: str, origin: str) -> None:
        folder_s = str(folder)
        existing = sys.modules.get(modname)
        if existing is not None:
            f = getattr(existing, "__file__", None) or ""
            if not f or not Path(f).resolve().is_relative_to(folder.resolve()):
                self._broken(modname, origin, f"a module named {modname!r} is already imported from "
                                              f"{f or 'built-in'}; rename the plugin module or package")
                return
        if folder_s not in sys.path:
            sys.path.append(folder_s)  # after the library's own paths: never shadows them
        importlib.invalidate_caches()
        try:
            spec = importlib.util.find_spec(modname)
        except Exception as e:  # noqa: BLE001
            self._broken(modname, origin, f"{type(e).__name__}: {e}")
            return
        where = spec.origin if spec is not None and spec.origin not in (None, "built-in", "frozen") else None
        if spec is None or where is None or not Path(where).resolve().is_relative_to(folder.resolve()):
            self._broken(modname, origin, f"a module named {modname!r} exists outside the plugin folder "
                                          f"({where or 'built-in'}) and comes first on sys.path; rename the "
                                          f"plugin module or package")
            return
        self.first_party.add(modname)
        self._walk_module(modname, origin)

    def _walk_module(self, modname: str, origin: str) -> None:
        """Register the stages of a module, or of a package and everything below it."""
        try:
            spec = importlib.util.find_spec(modname)
        except Exception as e:  # noqa: BLE001
            self._broken(modname, origin, f"{type(e).__name__}: {e}")
            return
        if spec is None:
            self._broken(modname, origin, "module not found")
            return
        self._scan(modname, spec.origin, origin)
        if spec.submodule_search_locations is not None:
            self._walk_paths(list(spec.submodule_search_locations), modname + ".", origin)

    def _walk_paths(self, paths: list[str], prefix: str, origin: str) -> None:
        for info in sorted(pkgutil.iter_modules(paths, prefix), key=lambda i: i.name):
            try:
                spec = info.module_finder.find_spec(info.name)  # type: ignore[union-attr]
            except Exception as e:  # noqa: BLE001
                self._broken(info.name, origin, f"{type(e).__name__}: {e}")
                continue
            if spec is None:
                continue
            self._scan(info.name, spec.origin, origin)
            if info.ispkg and spec.submodule_search_locations:
                self._walk_paths(list(spec.submodule_search_locations), info.name + ".", origin)

    def _scan(self, modname: str, file: str | None, origin: str) -> None:
        stamp = None
        if file and os.path.isfile(file):
            st = os.stat(file)
            stamp = [file, st.st_size, st.st_mtime_ns, st.st_ino]
            rec = self._index.data.get(modname)
            if rec is not None and rec.get("stamp") == stamp and modname not in sys.modules:
                for kind, name, qual in rec["stages"]:
                    self._add_record(PluginRecord(f"{kind}/{name}", modname, qual, origin))
                return
        try:
            module = importlib.import_module(modname)
        except BaseException as e:  # noqa: BLE001 - includes SystemExit from a hostile plugin
            if isinstance(e, KeyboardInterrupt):
                raise
            self._broken(modname, origin, f"import failed: {type(e).__name__}: {e}")
            return
        found, all_ok = [], True
        for obj in list(vars(module).values()):
            if not (isinstance(obj, type) and issubclass(obj, Stage) and obj is not Stage):
                continue
            if obj.__module__ != modname or not getattr(obj, "kind", None) or not getattr(obj, "name", None):
                continue
            if self._add_class(obj, origin):
                found.append([obj.kind, obj.name, obj.__qualname__])
            else:
                all_ok = False
        if stamp is not None and all_ok:
            self._index.data[modname] = {"stamp": stamp, "stages": found}
            self._index.dirty = True

    def _add_class(self, cls: Any, origin: str) -> bool:
        try:
            validate_stage_class(cls)
        except PluginValidationError as e:
            self._broken(e.label, origin, str(e))
            return False
        self._add_record(PluginRecord(cls.plugin_id(), cls.__module__, cls.__qualname__, origin, cls))
        return True

    def _add_record(self, rec: PluginRecord) -> None:
        old = self.records.get(rec.plugin_id)
        if old is not None:
            if (old.module, old.qualname) != (rec.module, rec.qualname):
                log.warning("plugin %s is defined twice: %s:%s (%s) and %s:%s (%s); keeping the first",
                            rec.plugin_id, old.module, old.qualname, old.origin, rec.module, rec.qualname,
                            rec.origin)
            return
        self.records[rec.plugin_id] = rec

    def _broken(self, what: str, origin: str, error: str) -> None:
        self.broken.append(BrokenPlugin(what, origin, error))
        if self._discovering:
            log.info("broken plugin %s (%s): %s", what, origin, error)
        else:
            log.warning("broken plugin %s (%s): %s", what, origin, error)

    # ------------------------------------------------------------------ lookup
    def ids(self) -> list[str]:
        """Every registered ``KIND/NAME``, sorted (imports the pending ``plugin_paths`` modules)."""
        self.discover()
        self.load_pending()
        return sorted(self.records)

    def suggest(self, plugin_id: str) -> list[str]:
        """Closest registered ids to a misspelt one: in the same kind, else in kinds spelt alike."""
        ids = self.ids()
        kind, _, name = plugin_id.partition("/")
        same_kind = [i for i in ids if i.startswith(kind + "/")]
        if same_kind:
            return close_matches(plugin_id, same_kind) or same_kind[:5]
        kinds = close_matches(kind, list(self.by_kind()), cutoff=0.75)
        pool = [i for i in ids if i.split("/")[0] in kinds]
        return close_matches(plugin_id, pool) or pool[:5]

    def explain_unknown(self, plugin_id: str) -> str:
        """A fix for an unknown ``KIND/NAME``: close ids, or the broken module that should define it."""
        kind, _, name = plugin_id.partition("/")
        related = [b for b in self.broken if kind in b.what.split(".") or name in b.what.split(".")]
        parts = []
        if related:
            b = related[0]
            parts.append(f"module {b.what} should define it but is broken: {b.error}")
        kinds = self.by_kind()
        if kind not in kinds:
            parts.append(f"no plugin of kind {kind!r} is registered (kinds: {', '.join(kinds) or 'none'})")
        near = self.suggest(plugin_id)
        if near:
            parts.append(f"did you mean {', '.join(near)}?")
        return "; ".join(parts) or "list the plugins with `keypose-flow plugins`"

    def get(self, plugin_id: str) -> type:
        """The stage class for ``KIND/NAME`` (importing its module if needed).

        Raises
        ------
        KeyError
            Unknown id (message lists the closest ids).
        PluginValidationError
            The module changed since it was indexed and no longer defines a valid stage.
        """
        self.discover()
        rec = self.records.get(plugin_id)
        if rec is None and self._pending:
            self.load_pending()
            rec = self.records.get(plugin_id)
        if rec is None:
            near = self.suggest(plugin_id)
            hint = f"; did you mean {', '.join(near)}?" if near else "; see `keypose-flow plugins`"
            raise KeyError(f"unknown plugin {plugin_id!r}{hint}")
        if rec.cls is None:
            try:
                module = importlib.import_module(rec.module)
                obj: Any = module
                for part in rec.qualname.split("."):
                    obj = getattr(obj, part)
            except Exception as e:  # noqa: BLE001
                self._index.data.pop(rec.module, None)
                self._index.dirty = True
                raise PluginValidationError(plugin_id, f"cannot import {rec.module}:{rec.qualname}: "
                                                       f"{type(e).__name__}: {e}") from e
            validate_stage_class(obj)
            rec.cls = obj
        return rec.cls

    def register(self, cls: type, origin: str = "registered in code") -> type:
        """Register a stage class directly (validated); returns it."""
        validate_stage_class(cls)
        self._add_record(PluginRecord(cls.plugin_id(), cls.__module__, cls.__qualname__, origin, cls))
        self.first_party.add(cls.__module__.split(".")[0])
        return cls

    def by_kind(self) -> dict[str, list[str]]:
        """``{kind: [name, ...]}`` of every registered stage."""
        out: dict[str, list[str]] = {}
        for pid in self.ids():
            k, n = pid.split("/", 1)
            out.setdefault(k, []).append(n)
        return out
