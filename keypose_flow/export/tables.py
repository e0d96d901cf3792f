"""Per-frame poses as CSV and JSON (root, heading, phase, α and the 15 markers)."""
from __future__ import annotations

import io
import json
from typing import Mapping, Sequence

import numpy as np

__all__ = ["pose_table", "to_csv", "to_json", "read_csv", "runner_up_filename", "RUNNER_UP"]

#: the suffix of the runner-up chain's files (``poses_runner_up.bvh`` beside ``poses.bvh``)
RUNNER_UP = "_runner_up"


def pose_table(poses: Mapping[str, np.ndarray], marker_names: Sequence[str], fps: float
               ) -> tuple[list[str], np.ndarray]:
    """Flatten a poses artefact into one row per frame.

    Parameters
    ----------
    poses : mapping
        The poses contract: ``phase (T,)``, ``alpha (T, m)``, ``root_pos (T, 3)``, ``heading (T,)``,
        ``markers (T, J, 3)``, ``valid (T,)``, optional ``frame_kind (T,)`` (0 refined, 1 interpolated,
        2 held, 3 extrapolated; 0 when absent).
    marker_names : sequence of str, length J
    fps : float

    Returns
    -------
    columns : list of str
        ``frame, time_s, valid, frame_kind, phase, root_x_m, root_y_m, root_z_m, heading_rad, alpha_1..m,
        <marker>_x_m, <marker>_y_m, <marker>_z_m`` …
    rows : ndarray of shape (T, C) float
    """
    T = len(poses["heading"])
    alpha = np.asarray(poses["alpha"], float).reshape(T, -1)
    mk = np.asarray(poses["markers"], float).reshape(T, -1)
    kind = np.asarray(poses.get("frame_kind", np.zeros(T)), float).reshape(T)
    cols = ["frame", "time_s", "valid", "frame_kind", "phase", "root_x_m", "root_y_m", "root_z_m", "heading_rad"]
    cols += [f"alpha_{i + 1}" for i in range(alpha.shape[1])]
    cols += [f"{n}_{a}_m" for n in marker_names for a in "xyz"]
    rows = np.column_stack([np.arange(T), np.arange(T) / fps, np.asarray(poses["valid"], float), kind,
                            np.asarray(poses["phase"], float), np.asarray(poses["root_pos"], float),
                            np.asarray(poses["heading"], float), alpha, mk])
    if rows.shape[1] != len(cols):
        raise ValueError(f"pose_table: {len(cols)} columns named but {rows.shape[1]} built; "
                         "marker_names must have one name per marker")
    return cols, rows


def to_csv(columns: Sequence[str], rows: np.ndarray) -> str:
    """CSV text with a header line; integers written without decimals, others with 6 decimals."""
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    fmt = ["%d" if c in ("frame", "valid", "frame_kind") else "%.6f" for c in columns]
    np.savetxt(buf, rows, delimiter=",", fmt=fmt)
    return buf.getvalue()


def read_csv(text: str) -> tuple[list[str], np.ndarray]:
    """Parse :func:`to_csv` output back to (columns, rows)."""
    lines = text.splitlines()
    cols = lines[0].split(",")
    rows = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2)
    return cols, rows


def to_json(columns: Sequence[str], rows: np.ndarray, meta: Mapping | None = None) -> str:
    """JSON text: ``{"meta": {...}, "frames": [{column: value, ...}, ...]}`` (NaN written as null)."""
    frames = []
    for r in rows:
        d = {}
        for c, v in zip(columns, r):
            d[c] = None if not np.isfinite(v) else (int(v) if c in ("frame", "frame_kind") else
                                                      bool(v) if c == "valid" else float(v))
        frames.append(d)
    return json.dumps({"meta": dict(meta or {}), "frames": frames})


def runner_up_filename(filename: str) -> str:
    """The runner-up chain's file beside ``filename``: ``poses.bvh`` -> ``poses_runner_up.bvh``,
    ``poses`` -> ``poses_runner_up`` (the suffix goes before the first extension)."""
    stem, dot, ext = str(filename).partition(".")
    return stem + RUNNER_UP + dot + ext
