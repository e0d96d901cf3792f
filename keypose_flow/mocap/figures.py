"""Small pictures of poses for people to look at: rendered body tiles and contact sheets.

Rendering uses the part-label renderer (:func:`keypose_flow.render.parts.render_labels`) with the
standard body, a fixed colour per part, and an orthographic-like distant camera.
"""
from __future__ import annotations

from typing import Sequence

from keypose_flow.lazy import cv2
import numpy as np

from ..body import BodyModel, standard_body
from ..camera import Camera, intrinsics, look_at
from ..render.parts import render_labels

__all__ = ["part_palette", "render_pose_tile", "contact_sheet", "motion_sheet", "keypose_sheet"]


def part_palette(n_parts: int) -> np.ndarray:
    """A fixed BGR colour (n_parts + 1, 3) uint8 per label; 0 (background) is white."""
    hues = (np.arange(n_parts) * 37) % 180
    hsv = np.stack([hues, np.full(n_parts, 170), np.full(n_parts, 210)], -1).astype(np.uint8)
    bgr = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2BGR)[0]
    return np.concatenate([np.full((1, 3), 255, np.uint8), bgr], axis=0)


def render_pose_tile(joints: np.ndarray, view_azimuth: float, body: BodyModel | None = None,
                     size: tuple[int, int] = (120, 160), metres_tall: float = 2.0,
                     label: str | None = None, centre: np.ndarray | None = None) -> np.ndarray:
    """Render one pose as a BGR tile.

    Parameters
    ----------
    joints : ndarray of shape (B, 3)
        World joints, metres.
    view_azimuth : float
        Direction, about +z, from the person to the camera (radians).
    body : BodyModel, optional
        Defaults to :func:`keypose_flow.body.standard_body` with hands.
    size : (width, height)
        Tile size in pixels.
    metres_tall : float
        World height the tile covers.
    label : str, optional
        Text drawn in the top-left corner.
    centre : ndarray of shape (3,), optional
        World point at the tile's centre (default: below the root at mid-height).

    Returns
    -------
    ndarray of shape (height, width, 3), uint8 BGR
    """
    body = body or standard_body(hands=True)
    w, h = size
    c = np.array([joints[0, 0], joints[0, 1], metres_tall / 2.0]) if centre is None else np.asarray(centre)
    dist = 30.0
    eye = c + dist * np.array([np.cos(view_azimuth), np.sin(view_azimuth), 0.0])
    R, t = look_at(eye, c)
    f = h / metres_tall * dist
    cam = Camera(intrinsics(f, w, h), R, t, w, h)
    lab = render_labels(body.segments(joints), body.radii, cam)
    img = part_palette(body.n_parts)[lab]
    ground = cam.project(np.array([[c[0], c[1], 0.0]]))[0][0]
    gv = int(round(ground[1]))
    if 0 <= gv < h:
        img[gv, :] = (160, 160, 160)
    if label:
        cv2.putText(img, label, (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def contact_sheet(tiles: Sequence[np.ndarray], columns: int, title: str | None = None,
                  highlight: Sequence[bool] | None = None) -> np.ndarray:
    """Arrange equal-size tiles in a grid (BGR uint8), optionally framing some in red."""
    tiles = [t.copy() for t in tiles]
    if highlight is not None:
        for t, hl in zip(tiles, highlight):
            if hl:
                cv2.rectangle(t, (0, 0), (t.shape[1] - 1, t.shape[0] - 1), (0, 0, 255), 2)
    h, w = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.full((rows * h, columns * w, 3), 255, np.uint8)
    for i, t in enumerate(tiles):
        r, c = divmod(i, columns)
        sheet[r * h:(r + 1) * h, c * w:(c + 1) * w] = t
    if title:
        bar = np.full((18, sheet.shape[1], 3), 255, np.uint8)
        cv2.putText(bar, title, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        sheet = np.concatenate([bar, sheet], axis=0)
    return sheet


def _view_azimuth(activity: str, heading: float) -> float:
    """Walking: from the walker's left side; golf: face-on."""
    return heading + np.pi / 2 if activity == "walking" else heading


def motion_sheet(model, n_phases: int = 8, tile: tuple[int, int] = (80, 110), sigmas: float = 2.0,
                 body: BodyModel | None = None) -> np.ndarray:
    """Poses of a motion model along the phase, and along ±``sigmas`` σ of each component.

    Row 0 is the mean motion (α = 0) at ``n_phases`` phases (labelled with μ); then two rows per
    component i (labelled ``a<i> ±2sd``), at
    α_i = −2σᵢ and +2σᵢ (other coefficients 0), at the same phases. Walking is seen from the walker's
    left, golf face-on. Returns a BGR uint8 image.

    Parameters
    ----------
    model : keypose_flow.motion_model.MotionModel
    """
    body = body or standard_body(hands=True)
    mus = np.arange(n_phases) / n_phases if model.periodic else np.linspace(0, 1, n_phases)
    az = _view_azimuth(model.activity, 0.0)
    rows = []
    alphas = [("mean", np.zeros(model.n_components))]
    for i in range(model.n_components):
        for s in (-sigmas, sigmas):
            a = np.zeros(model.n_components)
            a[i] = s * np.sqrt(model.eigenvalues[i])
            alphas.append((f"a{i + 1} {s:+g}sd", a))
    for name, a in alphas:
        J = model.joints(mus, a, np.zeros((n_phases, 2)), np.zeros(n_phases))
        first = name == "mean"
        tiles = [render_pose_tile(J[k], az, body, tile, 2.0,
                                  (f"mu {mus[k]:.2f}" if first else (name if k == 0 else None)),
                                  centre=np.array([0.0, 0.0, 1.0]))
                 for k in range(n_phases)]
        rows.append(np.concatenate(tiles, axis=1))
    ve = model.variance_explained
    title = (f"{model.activity}: m={model.n_components}, variance explained "
             + " ".join(f"{v:.2f}" for v in ve))
    return contact_sheet([np.concatenate(rows, axis=0)], 1, title)


def keypose_sheet(trials, activity: str, offsets: Sequence[int] = (-6, 0, 6),
                  tile: tuple[int, int] = (76, 100), per_row: int = 3,
                  body: BodyModel | None = None) -> np.ndarray:
    """Contact sheet of the detected key postures of ``trials`` (each with neighbouring frames).

    Every key posture gets ``len(offsets)`` tiles (frames key + offset, the key itself framed in
    red), ``per_row`` key postures per row; walking is seen from the walker's left, golf face-on.
    """
    from .kinematics import forward_kinematics
    from .keyposes import KEY_NAMES, find_keyposes
    from .markers import heading_from_joints

    body = body or standard_body(hands=True)
    groups = []
    for tr in trials:
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
        k = find_keyposes(activity, tr.skeleton, J, tr.fps)
        if activity == "walking":
            d = J[-1, 0, :2] - J[0, 0, :2]
            heading = float(np.arctan2(d[1], d[0]))
        else:
            heading = float(heading_from_joints(tr.skeleton, J[k.frames[0]][None])[0])
        az = _view_azimuth(activity, heading)
        for name, f in zip(k.names, k.frames):
            tiles, hl = [], []
            for o in offsets:
                g = int(np.clip(f + o, 0, tr.n_frames - 1))
                lab = f"{tr.name} {g}" if o == 0 else f"{g}"
                tiles.append(render_pose_tile(J[g], az, body, tile, 2.0, lab,
                                              centre=np.r_[J[f, 0, :2], 1.0]))
                hl.append(o == 0)
            groups.append(contact_sheet(tiles, len(tiles), highlight=hl))
    keys = "/".join(dict.fromkeys(n for n in KEY_NAMES[activity]))
    return contact_sheet(groups, per_row, f"{activity} ({keys}): automatic key postures (red) and "
                         f"frames {', '.join(f'{o:+d}' for o in offsets if o)}")
