"""Acclaim ASF skeleton reader (CMU flavour), converting y-up file units to metres, z up.

See :mod:`keypose_flow.mocap.skeleton` for the conventions; errors name the file and the line.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..textio import InputError  # a ValueError: bad input, reported in one line with exit code 2
from .rotations import euler_to_matrix
from .skeleton import CMU_LENGTH_TO_M, Y_UP_TO_Z_UP, Skeleton

__all__ = ["read_asf", "MocapFormatError"]


class MocapFormatError(InputError):
    """A motion-capture file is unreadable or inconsistent; the message names the file and line."""


def _fail(path, lineno, msg):
    raise MocapFormatError(f"{path}:{lineno}: {msg}")


def read_asf(path: str | Path) -> Skeleton:
    """Read an ASF skeleton.

    Parameters
    ----------
    path : str or Path
        An Acclaim ``.asf`` file with ``:units length`` (default 1.0) and ``angle deg``.

    Returns
    -------
    Skeleton
        Bones in ASF id order after the root, offsets in metres (``value / length * 0.0254``), z up.

    Raises
    ------
    MocapFormatError
        Missing sections, unknown keywords in a bone, a hierarchy naming an undefined bone, or a bone
        not reachable from the root; the message gives ``file:line``.
    """
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as e:
        raise MocapFormatError(f"{path}: cannot read ASF file ({e})") from e
    doc = _parse_sections(path, lines)
    if not doc.bones:
        _fail(path, len(lines), "no :bonedata section with bones")
    if "root" not in doc.hierarchy:
        _fail(path, len(lines), "no :hierarchy line starting with 'root'")
    by_name = {b["name"]: b for b in doc.bones}
    parent = _parents(path, doc.hierarchy, by_name)
    order = _root_first_order(path, doc.bones, parent, by_name)
    return _skeleton(path, doc, order, parent, by_name)


@dataclass
class _AsfDoc:
    """What the sections of an ASF file say (bones as dicts with their line numbers)."""

    name: str
    length_unit: float = 1.0
    deg: bool = True
    root_order: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")
    bones: list[dict] = field(default_factory=list)
    hierarchy: dict[str, list[str]] = field(default_factory=dict)   # parent -> children and "@line"


def _parse_sections(path: Path, lines: list[str]) -> _AsfDoc:
    """One pass over the lines: units, root order, bone blocks, hierarchy."""
    doc = _AsfDoc(path.stem)
    section, cur = None, None
    for no, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        tok = line.split()
        if tok[0].startswith(":"):
            section = tok[0][1:].lower()
            if section == "name" and len(tok) > 1:
                doc.name = tok[1]
            continue
        key = tok[0].lower()
        if section == "units":
            if key == "length":
                doc.length_unit = float(tok[1])
            elif key == "angle":
                doc.deg = tok[1].lower().startswith("deg")
        elif section == "root":
            if key == "order":
                doc.root_order = tuple(t.lower() for t in tok[1:])
        elif section == "bonedata":
            cur = _bone_line(path, no, line, tok, cur, doc.bones)
        elif section == "hierarchy":
            if key in ("begin", "end"):
                continue
            doc.hierarchy.setdefault(tok[0], []).extend(tok[1:])
            doc.hierarchy[tok[0]].append(f"@{no}")
    return doc


def _bone_line(path: Path, no: int, line: str, tok: list[str], cur: dict | None, bones: list[dict]
               ) -> dict | None:
    """Apply one line of :bonedata to the bone being read (``cur``); returns the bone still open."""
    key = tok[0].lower()
    if key == "begin":
        return {"line": no, "dof": (), "limits": [], "axis": np.zeros(3), "order": "xyz"}
    if key == "end":
        if cur is None or "name" not in cur:
            _fail(path, no, "bone without a name")
        for k in ("direction", "length"):
            if k not in cur:
                _fail(path, cur["line"], f"bone {cur['name']!r} has no {k!r}")
        bones.append(cur)
        return None
    if cur is None:
        _fail(path, no, f"{tok[0]!r} outside a begin/end block")
    if key == "name":
        cur["name"] = tok[1]
    elif key == "direction":
        cur["direction"] = np.array([float(v) for v in tok[1:4]])
    elif key == "length":
        cur["length"] = float(tok[1])
    elif key == "axis":
        cur["axis"] = np.array([float(v) for v in tok[1:4]])
        cur["order"] = tok[4].lower() if len(tok) > 4 else "xyz"
    elif key == "dof":
        cur["dof"] = tuple(t.lower() for t in tok[1:])
    elif key == "limits":
        cur["limits"].append(_parse_limit(path, no, line[len(tok[0]):]))
    elif line.startswith("("):
        cur["limits"].append(_parse_limit(path, no, line))
    elif key not in ("id", "bodymass", "cofmass"):
        _fail(path, no, f"unknown keyword {tok[0]!r} in bone {cur.get('name', '?')!r}")
    return cur


def _parents(path: Path, hierarchy: dict[str, list[str]], by_name: dict[str, dict]) -> dict[str, str]:
    """Bone -> parent name from the :hierarchy lines (every name must be a defined bone)."""
    parent: dict[str, str] = {}
    for p, kids in hierarchy.items():
        where = next((int(k[1:]) for k in kids if k.startswith("@")), 0)
        if p != "root" and p not in by_name:
            _fail(path, where, f"hierarchy names bone {p!r} that :bonedata does not define")
        for k in kids:
            if k.startswith("@"):
                continue
            if k not in by_name:
                _fail(path, where, f"hierarchy names bone {k!r} that :bonedata does not define")
            parent[k] = p
    return parent


def _root_first_order(path: Path, bones: list[dict], parent: dict[str, str], by_name: dict[str, dict]
                      ) -> list[str]:
    """Root first, then the bones in ASF order with every parent before its children."""
    order, placed, pending = ["root"], {"root"}, [b["name"] for b in bones]
    while pending:
        ready = next((n for n in pending if parent.get(n) in placed), None)
        if ready is None:
            n = pending[0]
            _fail(path, by_name[n]["line"], f"bone {n!r} is not connected to the root in :hierarchy")
        order.append(ready)
        placed.add(ready)
        pending.remove(ready)
    return order


def _skeleton(path: Path, doc: _AsfDoc, order: list[str], parent: dict[str, str], by_name: dict[str, dict]
              ) -> Skeleton:
    """Offsets in metres, z up, axes, dofs and limits in ``order``."""
    idx = {n: i for i, n in enumerate(order)}
    B = len(order)
    scale = 0.0254 / doc.length_unit if doc.length_unit != 0.45 else CMU_LENGTH_TO_M
    ang = np.pi / 180.0 if doc.deg else 1.0
    A = Y_UP_TO_Z_UP
    parents = np.full(B, -1, np.int64)
    offsets = np.zeros((B, 3))
    axis = np.zeros((B, 3, 3))
    axis[0] = A  # root: ASF orientation 0 (CMU); the root's own 'axis' letters set its dof order
    limits = np.full((B, 3, 2), np.nan)
    dofs: list[tuple[str, ...]] = [doc.root_order]
    for n in order[1:]:
        b = by_name[n]
        i = idx[n]
        parents[i] = idx[parent[n]]
        d = b["direction"]
        nd = np.linalg.norm(d)
        if nd == 0:
            _fail(path, b["line"], f"bone {n!r} has a zero direction")
        offsets[i] = A @ (d / nd) * b["length"] * scale
        axis[i] = A @ euler_to_matrix(b["axis"] * ang, b["order"])
        dofs.append(b["dof"])
        for k, lim in enumerate(b["limits"][:3]):
            limits[i, k] = lim
        if len(b["limits"]) not in (0, len(b["dof"])):
            _fail(path, b["line"], f"bone {n!r} has {len(b['dof'])} dofs but {len(b['limits'])} limits")
    return Skeleton(tuple(order), parents, offsets, axis, tuple(dofs), limits, doc.name)


def _parse_limit(path, no, text):
    t = text.replace("(", " ").replace(")", " ").split()
    try:
        lo, hi = (float(v) for v in t[:2])
    except ValueError:
        _fail(path, no, f"cannot parse limits {text.strip()!r}")
    return lo, hi
