"""Shared helpers of the export stages: marker names, per-frame cameras, and the one file write."""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from keypose_flow.export.images import bytes_to_array
from keypose_flow.export.skeleton import camera_from_ground_homography


def marker_names(scene: dict | None) -> list[str]:
    """Names of the 15 markers: the scene's ground truth, else ``keypose_flow.mocap.MARKER_NAMES``."""
    gt = (scene or {}).get("groundtruth")
    if isinstance(gt, dict) and "marker_names" in gt:
        return [str(n) for n in np.asarray(gt["marker_names"]).astype(str)]
    try:
        from keypose_flow.mocap import MARKER_NAMES
    except ImportError as exc:  # pragma: no cover - mocap always ships with the package
        raise RuntimeError("export: no marker names (the scene has no ground truth and "
                           "keypose_flow.mocap.MARKER_NAMES is unavailable)") from exc
    return list(MARKER_NAMES)


def frame_cameras(scene: dict, registration: dict | None, source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame (K, R (T,3,3), t (T,3)) for reprojection.

    ``source="registration"``: the method's own cameras, recovered from the ground homographies of the
    registration stage (or the scene's reference homography for a static camera when no registration is
    connected). ``source="groundtruth"``: the scene's true cameras.
    """
    T = len(scene["frames"])
    K = np.asarray(scene["K"], float)
    if source == "groundtruth":
        gt = scene.get("groundtruth")
        if not isinstance(gt, dict) or "R" not in gt:
            raise ValueError("export: camera='groundtruth' needs a scene with groundtruth R, t; "
                             "use camera='registration'")
        Kt = np.asarray(gt.get("K", K), float)
        return Kt, np.asarray(gt["R"], float), np.asarray(gt["t"], float)
    if registration is not None:
        H = np.asarray(registration["H_ground"], float)
    elif bool(scene.get("static_camera", False)):
        H = np.broadcast_to(np.asarray(scene["H_ground_ref"], float), (T, 3, 3)).copy()
    else:
        raise ValueError("export: a moving camera needs the registration input (ground homographies) "
                         "connected, or camera='groundtruth' on a synthetic scene")
    R, t = camera_from_ground_homography(K, H)
    return K, R, t


def scene_slug(scene: dict | None) -> str:
    """The scene's name as a folder name: characters other than letters, digits, ``.``, ``_`` and ``-``
    become ``_``; ``"scene"`` when the scene has no name."""
    name = str((scene or {}).get("name", "") or "")
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return slug or "scene"


def out_folder(out_dir: str, inputs: dict) -> str:
    """Where an export writes: its own ``out_dir`` when set (``{scene}`` there is replaced by the scene's
    name), else the path of the ``folder`` input (``export/folder``: one parameter moves every export of
    a pipeline), else ``''`` (keep the file only in the artefact)."""
    if out_dir:
        return out_dir.replace("{scene}", scene_slug(inputs.get("scene")))
    folder = inputs.get("folder")
    if isinstance(folder, dict) and folder.get("path"):
        return str(folder["path"])
    return ""


def write_file(out_dir: str, filename: str, data: bytes, log) -> str:
    """Write ``data`` to ``out_dir/filename`` atomically (temp + rename); return the path ('' if no out_dir)."""
    if not out_dir:
        return ""
    d = Path(out_dir).expanduser()
    d.mkdir(parents=True, exist_ok=True)
    path = d / filename
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    log.info("wrote %s (%d bytes)", path, len(data))
    return str(path)


def file_artefact(data: bytes, path: str, mime: str, **extra) -> dict:
    """The artefact of an exported file: its bytes as uint8, where it was written, and its type."""
    return {"bytes": bytes_to_array(data), "path": path, "mime": mime, "n_bytes": len(data), **extra}
