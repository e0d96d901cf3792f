"""Acclaim AMC motion reader and :func:`load_trial` (a CMU trial as root positions + local rotations).

An AMC file lists frames; each frame is its number on a line of its own followed by one line per bone
with degrees of freedom: ``name v1 v2 ...`` in the order of the bone's ASF ``dof`` line (the root: its
``order`` line, translations in ASF length units). Rotations are degrees.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .asf import MocapFormatError, read_asf
from .rotations import euler_to_matrix, matrix_to_rotvec
from .skeleton import CMU_LENGTH_TO_M, Y_UP_TO_Z_UP, Skeleton

__all__ = ["Trial", "read_amc", "load_trial", "decode_dofs", "MAX_VALUE"]

#: largest accepted AMC value: degrees (a few turns at most) or ASF length units (CMU: ~1/0.45 inch)
MAX_VALUE = 1e6
#: an AMC file larger than this is refused (bytes; a 10-minute 120 fps CMU trial is ~40 MB)
MAX_AMC_BYTES = 512 << 20


@dataclass(frozen=True, eq=False)
class Trial:
    """One motion-capture trial.

    Attributes
    ----------
    skeleton : Skeleton
    fps : float
        Frames per second (CMU: 120).
    root_pos : ndarray of shape (T, 3)
        Root (sacroiliac) positions, world metres, z up.
    rotations : ndarray of shape (T, B, 3)
        Local rotation vectors (radians) of every bone in the world frame convention of
        :mod:`keypose_flow.mocap.skeleton`; the root's is its world orientation.
    name : str
        Trial name, e.g. ``"07_01"``.
    """

    skeleton: Skeleton
    fps: float
    root_pos: np.ndarray
    rotations: np.ndarray
    name: str = ""

    @property
    def n_frames(self) -> int:
        """Number of frames T."""
        return int(self.root_pos.shape[0])

    def slice(self, start: int, stop: int) -> "Trial":
        """Frames ``start:stop`` as a new trial."""
        return Trial(self.skeleton, self.fps, self.root_pos[start:stop].copy(),
                     self.rotations[start:stop].copy(), self.name)


def read_amc(path: str | Path, skeleton: Skeleton) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """Parse an AMC file against its skeleton.

    Parameters
    ----------
    path : str or Path
    skeleton : Skeleton
        From :func:`keypose_flow.mocap.asf.read_asf`; fixes which bones exist and how many values each
        line must have.

    Returns
    -------
    values : dict of str -> ndarray of shape (T, k)
        Raw file values per bone with k dofs (degrees; root translations in file units).
    frame_numbers : ndarray of shape (T,), int

    Raises
    ------
    MocapFormatError
        A bone the skeleton lacks, a line with the wrong number of values or a non-number, a value
        that is not finite or beyond :data:`MAX_VALUE` (degrees or ASF length units), frame numbers
        that do not count up by one, a frame missing some bones (truncated), no frames at all, a file
        that is not UTF-8 text or not a regular file; the message gives ``file:line``.
    """
    from ..textio import TextInputError, read_text
    path = Path(path)
    try:
        lines = read_text(path, "AMC file", MAX_AMC_BYTES).splitlines()
    except TextInputError as e:
        raise MocapFormatError(str(e)) from None
    ndof = {n: len(d) for n, d in zip(skeleton.bone_names, skeleton.dofs) if len(d) > 0}
    rows: dict[str, list[list[float]]] = {n: [] for n in ndof}
    frames: list[int] = []
    seen: set[str] = set()
    frame_line = 0

    def close_frame():
        missing = [n for n in ndof if n not in seen]
        if missing:
            raise MocapFormatError(
                f"{path}:{frame_line}: frame {frames[-1]} is truncated: no values for "
                f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''} (skeleton {skeleton.name!r})")

    for no, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#") or line.startswith(":"):
            continue
        tok = line.split()
        if len(tok) == 1 and tok[0].isdigit():
            if frames:
                close_frame()
            num = int(tok[0])
            if frames and num != frames[-1] + 1:
                raise MocapFormatError(f"{path}:{no}: frame {num} follows frame {frames[-1]}; AMC frame numbers "
                                       f"must count up by one (out of order, repeated or missing frames)")
            frames.append(num)
            seen = set()
            frame_line = no
            continue
        if not frames:
            raise MocapFormatError(f"{path}:{no}: bone line {tok[0]!r} before the first frame number")
        name = tok[0]
        if name not in ndof:
            known = name in skeleton.bone_names
            why = "has no degrees of freedom in" if known else "is not a bone of"
            raise MocapFormatError(f"{path}:{no}: bone {name!r} {why} skeleton {skeleton.name!r}; "
                                   "is this the right .asf for this motion?")
        if name in seen:
            raise MocapFormatError(f"{path}:{no}: bone {name!r} appears twice in frame {frames[-1]}")
        if len(tok) - 1 != ndof[name]:
            raise MocapFormatError(f"{path}:{no}: bone {name!r} has {len(tok) - 1} values, its ASF dof "
                                   f"line declares {ndof[name]}")
        try:
            vals = [float(v) for v in tok[1:]]
        except ValueError:
            raise MocapFormatError(f"{path}:{no}: non-numeric value in {line[:120]!r}") from None
        if not all(abs(v) <= MAX_VALUE for v in vals):  # also NaN and inf
            raise MocapFormatError(f"{path}:{no}: bone {name!r} has a value that is not finite or beyond "
                                   f"{MAX_VALUE:g} ({line[:120]!r}); the file is damaged")
        rows[name].append(vals)
        seen.add(name)
    if not frames:
        raise MocapFormatError(f"{path}:{len(lines)}: no frames")
    close_frame()
    return {n: np.asarray(v, float).reshape(len(frames), ndof[n]) for n, v in rows.items()}, \
        np.asarray(frames, np.int64)


def decode_dofs(skeleton: Skeleton, values: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Turn raw AMC values into root positions and local rotation vectors.

    Parameters
    ----------
    skeleton : Skeleton
    values : dict of str -> ndarray of shape (T, k)
        As returned by :func:`read_amc`.

    Returns
    -------
    root_pos : ndarray of shape (T, 3)
        Metres, z up.
    rotations : ndarray of shape (T, B, 3)
        ``L_b = F_b @ M_b @ F_bᵀ`` as rotation vectors, with ``M_b`` the dof rotations composed in
        file order (first applied first) and ``F_b`` the skeleton's axis frame.
    """
    T = next(iter(values.values())).shape[0]
    B = skeleton.n_bones
    deg = np.pi / 180.0
    root_pos = np.zeros((T, 3))
    rot = np.zeros((T, B, 3))
    for b, (name, dofs) in enumerate(zip(skeleton.bone_names, skeleton.dofs)):
        if not dofs:
            continue
        v = values[name]
        tcols = [i for i, d in enumerate(dofs) if d.startswith("t")]
        rcols = [i for i, d in enumerate(dofs) if d.startswith("r")]
        if tcols:
            t = np.zeros((T, 3))
            for i in tcols:
                t[:, "xyz".index(dofs[i][1])] = v[:, i]
            root_pos = t @ Y_UP_TO_Z_UP.T * CMU_LENGTH_TO_M if b == 0 else root_pos
        if rcols:
            M = euler_to_matrix(v[:, rcols] * deg, "".join(dofs[i][1] for i in rcols))
            F = skeleton.axis_frame[b]
            rot[:, b] = matrix_to_rotvec(F @ M @ F.T)
    return root_pos, rot


def load_trial(amc_path: str | Path, asf_path: str | Path, fps: float = 120.0) -> Trial:
    """Load a CMU trial.

    Parameters
    ----------
    amc_path, asf_path : str or Path
        The motion and its subject's skeleton.
    fps : float
        Frame rate of the AMC file (CMU: 120 frames/s).

    Returns
    -------
    Trial
        ``root_pos (T, 3)`` metres and ``rotations (T, B, 3)`` such that
        :func:`keypose_flow.mocap.kinematics.forward_kinematics` reproduces the CMU joint positions
        (converted to metres, z up). No floor levelling is applied here
        (see :func:`keypose_flow.mocap.floor.level_trial`).
    """
    skel = read_asf(asf_path)
    values, _ = read_amc(amc_path, skel)
    root_pos, rot = decode_dofs(skel, values)
    return Trial(skel, float(fps), root_pos, rot, Path(amc_path).stem)
