"""Code fingerprints: a digest per first-party module a stage's module imports, transitively.

A module's digest is taken over its AST with docstrings removed (comments never reach the AST), so
editing a comment or a docstring keeps the cache while changing a statement invalidates it. Imports
are followed statically (``import a.b``, ``from a import b``, relative imports, imports inside
functions) into the *first-party* packages only: ``keypose_flow``, ``keypose_flow_plugins``, the
stage's own top-level package and those loaded through a pipeline's ``plugin_paths``.

``from package import Name`` where the package's ``__init__`` only re-exports ``Name`` from one of its
modules (``from .scene import Scene``) depends on that module and on the ``__init__``'s own source,
not on everything else the ``__init__`` imports: a stage that uses ``Scene`` keeps its cache when
``artefacts/poses.py`` changes. (The re-exporting ``__init__`` still runs those imports when Python
loads the package; a sibling module that changed ``Name``'s behaviour by side effect at import time
would be missed — the first-party packages do not do that.) ``import package`` and names the
``__init__`` defines itself depend on the package and everything it imports, as before.
"""
from __future__ import annotations

import ast
import importlib.util
import os
import logging
import sys
import threading
from typing import Any, Iterable

from .hashing import digest_bytes

log = logging.getLogger(__name__)

__all__ = ["Fingerprinter", "strip_docstrings", "source_digest", "find_spec_without_import"]

DEFAULT_FIRST_PARTY = ("keypose_flow", "keypose_flow_plugins")


#: per process: {module: (stat stamp, digest, deps, module object)} of modules fingerprinted once they
#: were imported; valid while that same module object is the one in ``sys.modules``
_IMPORTED: dict[str, tuple[list, str, list[str], object]] = {}
_WARNED: set[str] = set()
#: ``ast.parse`` from two threads at once can fail in CPython 3.11 ("SystemError: AST constructor
#: recursion depth mismatch", CPython gh-106905); stages run in threads, so fingerprints are serial
_AST_LOCK = threading.RLock()


def strip_docstrings(tree: ast.AST) -> ast.AST:
    """Remove module, class and function docstrings from a parsed tree (in place)."""
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


def source_digest(source: bytes) -> tuple[str, ast.AST | None]:
    """Digest of Python source without comments, docstrings or formatting; falls back to raw bytes."""
    with _AST_LOCK:
        try:
            tree = ast.parse(source)
        except SyntaxError:
            return "raw:" + digest_bytes(source), None
        strip_docstrings(tree)
        return digest_bytes(ast.dump(tree, include_attributes=False).encode("utf-8")), tree


def _imported_names(tree: ast.AST, modname: str, is_package: bool) -> list[tuple[str, list[str]]]:
    """``[(base module, [names imported from it])]`` with relative imports resolved."""
    out: list[tuple[str, list[str]]] = []
    pkg = modname if is_package else modname.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                out.append((a.name, []))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = pkg.split(".") if pkg else []
                if node.level - 1 > len(parts):
                    continue
                base_parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(base_parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base:
                out.append((base, [a.name for a in node.names if a.name != "*"]))
    return out


#: the dependency rule of the memo's records (older records are recomputed, never trusted)
RULE = 2
#: marks a dependency on a package's own ``__init__`` source, not on what it imports
OWN = "@own"


def _reexports(tree: ast.AST, modname: str, is_package: bool) -> dict[str, list[str]]:
    """``{name: [module, original name]}`` of the names a package's ``__init__`` imports at its top level
    from other modules (``from .scene import Scene`` -> ``{"Scene": ["<package>.scene", "Scene"]}``):
    its re-exports. A name the ``__init__`` also binds itself is left out (it is the package's own)."""
    if not is_package:
        return {}
    out: dict[str, list[str]] = {}
    defined: set[str] = set()
    for node in getattr(tree, "body", []):
        if isinstance(node, ast.ImportFrom):
            found = _imported_names(ast.Module(body=[node], type_ignores=[]), modname, True)
            if not found:
                continue
            base = found[0][0]
            for a in node.names:
                if a.name != "*":
                    out[a.asname or a.name] = [base, a.name]
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                defined.update(n.id for n in ast.walk(t) if isinstance(n, ast.Name))
    return {k: v for k, v in out.items() if k not in defined}


def find_spec_without_import(modname: str) -> Any:
    """The module spec of ``modname`` without importing (executing) any of its parent packages.

    :func:`importlib.util.find_spec` imports ``a`` and ``a.b`` to find ``a.b.c``: a package's
    ``__init__`` may import heavy libraries (scipy, cv2) that deciding a cache hit never needs. This asks
    the import system's finders (``sys.meta_path``) exactly as an import would, with the parent's search
    locations taken from its spec (or from the loaded parent, when it is already imported).

    Returns
    -------
    importlib.machinery.ModuleSpec or None
        None when the module (or a parent) cannot be found or the parent is not a package.
    """
    parts = modname.split(".")
    spec = None
    for i in range(len(parts)):
        name = ".".join(parts[: i + 1])
        mod = sys.modules.get(name)
        if mod is not None and getattr(mod, "__spec__", None) is not None:
            spec = mod.__spec__
            if i < len(parts) - 1:
                path = getattr(mod, "__path__", None)
                if path is None:
                    return None
            continue
        if i == 0:
            spec = importlib.util.find_spec(name)   # a top-level name: nothing is imported
        else:
            parent = sys.modules.get(".".join(parts[:i]))
            locs = list(getattr(parent, "__path__", None) or (spec.submodule_search_locations or []))
            if not locs:
                return None
            spec = None
            for finder in sys.meta_path:
                fs = getattr(finder, "find_spec", None)
                if fs is None:
                    continue
                spec = fs(name, locs)
                if spec is not None:
                    break
        if spec is None:
            return None
        if i < len(parts) - 1 and spec.submodule_search_locations is None:
            return None
    return spec


class Fingerprinter:
    """Computes ``{module: digest}`` for a module and its first-party imports.

    Parameters
    ----------
    first_party : iterable of str
        Top-level package names counted as first party (besides :data:`DEFAULT_FIRST_PARTY`).
    memo : dict, optional
        On-disk memo ``{path: [size, mtime_ns, inode, digest, [imports], module, {re-exports}, RULE]}``
        (shared with the cache; records of another rule are recomputed).
    """

    def __init__(self, first_party: Iterable[str] = (), memo: dict | None = None):
        self.first_party = set(DEFAULT_FIRST_PARTY) | set(first_party)
        self.memo: dict = memo if memo is not None else {}
        self.dirty = False
        self._done: dict[str, dict[str, str]] = {}
        self._busy: set[str] = set()   # source files being read (import cycles)

    def add_first_party(self, names: Iterable[str]) -> None:
        """Count more top-level packages as first party."""
        self.first_party |= set(names)
        self._done.clear()

    def _is_first_party(self, modname: str) -> bool:
        return modname.split(".")[0] in self.first_party

    def _locate(self, modname: str) -> tuple[str | None, bool]:
        """(source file, is_package) of a module, without importing it when it is not loaded."""
        mod = sys.modules.get(modname)
        if mod is not None and getattr(mod, "__file__", None):
            return mod.__file__, hasattr(mod, "__path__")
        try:
            spec = find_spec_without_import(modname)
        except (ImportError, ValueError, AttributeError):
            return None, False
        if spec is None or not spec.origin or spec.origin in ("built-in", "frozen"):
            return None, False
        return spec.origin, spec.submodule_search_locations is not None

    def _module(self, modname: str) -> tuple[str, list[str], dict] | None:
        """(digest, dependencies, re-exports) of a module, or None when it cannot be located."""
        path, is_pkg = self._locate(modname)
        if path is None:
            return None
        try:
            st = os.stat(path)
        except OSError:
            return None
        stamp = [st.st_size, st.st_mtime_ns, st.st_ino]
        snap = _IMPORTED.get(modname)
        if snap is not None and sys.modules.get(modname) is snap[3]:
            # the code running in this process is what was fingerprinted first: a file edited after
            # the import must not give the old code's results the new code's key
            if snap[0] != stamp and modname not in _WARNED:
                _WARNED.add(modname)
                log.warning("module %s changed on disk after this process imported it; its cache keys "
                            "keep the imported version — restart to run the new code", modname)
            return snap[1], snap[2], snap[4]
        r = self._module_from_disk(modname, path, is_pkg, stamp)
        if modname in sys.modules:
            _IMPORTED[modname] = (stamp, r[0], r[1], sys.modules[modname], r[2])
        return r

    def _exports(self, package: str) -> dict | None:
        """Re-exports of a first-party package's ``__init__`` (empty for a plain module); None while that
        module is itself being read (an import cycle: the caller then depends on it whole)."""
        path = self._locate(package)[0]
        if path is None or path in self._busy:
            return None
        r = self._module(package)
        return None if r is None else r[2]

    def _module_from_disk(self, modname: str, path: str, is_pkg: bool, stamp: list
                          ) -> tuple[str, list[str], dict]:
        rec = self.memo.get(path)
        if rec is not None and len(rec) == 8 and rec[:3] == stamp and rec[5:6] == [modname] and rec[7] == RULE:
            return rec[3], rec[4], rec[6]
        self._busy.add(path)
        try:
            return self._read_module(modname, path, is_pkg, stamp)
        finally:
            self._busy.discard(path)

    def _read_module(self, modname: str, path: str, is_pkg: bool, stamp: list) -> tuple[str, list[str], dict]:
        with open(path, "rb") as f:
            src = f.read()
        if path.endswith(".py"):
            digest, tree = source_digest(src)
        else:
            digest, tree = "bin:" + digest_bytes(src), None
        deps: list[str] = []
        exports: dict = {}
        if tree is not None:
            exports = {k: v for k, v in _reexports(tree, modname, is_pkg).items() if self._is_first_party(v[0])}
            for base, names in _imported_names(tree, modname, is_pkg):
                if not self._is_first_party(base):
                    continue
                whole = not names
                for n in names:
                    sub = f"{base}.{n}"
                    if self._locate(sub)[0] is not None:
                        deps.append(sub)
                        continue
                    src_mod = (self._exports(base) or {}).get(n) if base != modname else None
                    if src_mod is not None:
                        # a name the package re-exports: the module it comes from, and the package's
                        # own source (not everything else its __init__ imports)
                        orig = f"{src_mod[0]}.{src_mod[1]}"
                        deps.append(orig if self._locate(orig)[0] is not None else src_mod[0])
                        deps.append(base + OWN)
                    else:
                        whole = True
                if whole:
                    deps.append(base)
        deps = sorted(set(d for d in deps if d != modname and d != modname + OWN))
        self.memo[path] = stamp + [digest, deps, modname, exports, RULE]
        self.dirty = True
        return digest, deps, exports

    def fingerprint(self, modname: str) -> dict[str, str]:
        """``{module name: digest}`` for ``modname`` and every first-party module reachable from it."""
        with _AST_LOCK:     # one thread at a time: the memo and the AST walk are shared
            return self._fingerprint(modname)

    def _fingerprint(self, modname: str) -> dict[str, str]:
        if modname in self._done:
            return self._done[modname]
        out: dict[str, str] = {}
        followed: set[str] = set()
        todo = [(modname, True)]
        while todo:
            m, full = todo.pop()
            if m in followed or (not full and m in out):
                continue
            r = self._module(m)
            if r is None:
                out[m] = "unlocatable"
                followed.add(m)
                continue
            out[m] = r[0]
            if not full:        # a package's own source only (see the module docstring)
                continue
            followed.add(m)
            for d in r[1]:
                own = d.endswith(OWN)
                name = d[:-len(OWN)] if own else d
                if name not in followed:
                    todo.append((name, not own))
        self._done[modname] = dict(sorted(out.items()))
        return self._done[modname]
