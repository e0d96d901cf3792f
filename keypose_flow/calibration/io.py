"""Write an estimated camera as a ``camera.yaml`` that :func:`keypose_flow.scenes.bundle.read_bundle`
accepts as it is: K plus nine ground points of the reference frame (the estimate's ground plane seen by
the estimated camera), with the estimate's figures as comments.

The ground points are a 3 x 3 grid of image points below the horizon, back-projected onto the
estimated ground, rounded to the centimetre and projected again, so the image points are exact
projections of round ground coordinates and the reader's homography fit reproduces
``H_ground_ref``.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from ..camera import apply_homography
from .estimate import CameraEstimate

__all__ = ["write_estimate_yaml", "estimate_ground_points"]


def estimate_ground_points(estimate: CameraEstimate, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """An ``n x n`` grid of image points on the estimated ground, inside the image.

    Returns
    -------
    image_points : ndarray of shape (n * n, 2)
        Pixels of ``estimate.ref_frame``.
    ground_points : ndarray of shape (n * n, 2)
        Metres in the estimate's ground frame (origin below the camera), rounded to 1 cm.
    """
    W, H = estimate.width, estimate.height
    Hg = np.asarray(estimate.H_ground_ref, float)
    # rows between a little below the horizon and the bottom (the horizon may lie outside the image)
    top = max(0.35 * H, min(0.8 * H, estimate.horizon_v + 0.15 * H)) if np.isfinite(estimate.horizon_v) else 0.5 * H
    rows = np.linspace(top, 0.95 * (H - 1), n)
    cols = np.linspace(0.1 * (W - 1), 0.9 * (W - 1), n)
    uv = np.array([[u, v] for v in rows for u in cols])
    g = np.round(apply_homography(np.linalg.inv(Hg), uv), 2)
    ip = apply_homography(Hg, g)
    return ip, g


def write_estimate_yaml(path: str | Path, estimate: CameraEstimate, *, name: str | None = None,
                        video: str | None = None, fps: float | None = None,
                        stature_m: float | None = None) -> Path:
    """Write ``camera.yaml`` for an estimated camera.

    Parameters
    ----------
    path : path
        The file to write (a folder: ``camera.yaml`` inside it, created if needed).
    estimate : CameraEstimate
        A successful estimate (:func:`keypose_flow.calibration.estimate_camera`).
    name : str, optional
        The scene name.
    video : str, optional
        The ``video:`` entry (relative to the yaml file or absolute).
    fps : float, optional
        Frames per second (omit for a video file that has it).
    stature_m : float, optional
        Written as ``stature_m`` (default: the estimate's).

    Returns
    -------
    Path of the written file.

    Raises
    ------
    ValueError
        The estimate failed (its message says what to give instead).
    """
    if not estimate.success:
        raise ValueError(f"write_estimate_yaml: the camera estimate failed, nothing to write: {estimate.message}")
    p = Path(path)
    if p.is_dir() or p.suffix == "":
        p.mkdir(parents=True, exist_ok=True)
        p = p / "camera.yaml"
    else:
        p.parent.mkdir(parents=True, exist_ok=True)
    ip, gp = estimate_ground_points(estimate)
    doc: dict = {}
    if name:
        doc["name"] = str(name)
    if video:
        doc["video"] = str(video)
    if fps:
        doc["fps"] = float(fps)
    doc.update({"width": int(estimate.width), "height": int(estimate.height),
                "K": [[float(f"{v:.6g}") for v in row] for row in np.asarray(estimate.K, float)],
                "static_camera": bool(estimate.static),
                "stature_m": float(stature_m if stature_m is not None else estimate.stature_m),
                "ground": {"ref_frame": int(estimate.ref_frame),
                           "points": [{"image": [round(float(u), 2), round(float(v), 2)],
                                       "ground": [float(x), float(y)]} for (u, v), (x, y) in zip(ip, gp)]}})
    s = estimate.sigma
    assumed = f"; ASSUMED (not estimated): {', '.join(estimate.assumed)}" if estimate.assumed else ""
    given = f"; given: {', '.join(estimate.given)}" if estimate.given else ""
    head = [
        "# camera.yaml estimated from the person's boxes (keypose_flow.calibration; no ground points were marked).",
        f"# focal length {estimate.f_px:.1f} px (+- {s.get('focal_px', 0):.1f}), horizon at row "
        f"{estimate.horizon_v:.1f} px (+- {s.get('horizon_v', 0):.1f}) of the centre column,",
        f"# camera height {estimate.camera_height_m:.3f} m (+- {s.get('camera_height_m', 0):.3f}) for a person of "
        f"{estimate.stature_m:.2f} m, pitch {np.degrees(estimate.pitch_rad):.2f} deg, roll "
        f"{np.degrees(estimate.roll_rad):.2f} deg{given}{assumed}.",
        "# Ground frame: origin on the ground below the camera, X to the image right, Y ahead, metres; the points",
        "# below are that plane seen by the estimated camera in ground.ref_frame. Replace them with measured",
        "# points, or give focal_px / horizon_v / camera_height_m instead of them, to correct the estimate.",
    ]
    text = "\n".join(head) + "\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=200)
    p.write_text(text)
    return p
