"""Scene bundles: read and write ``camera.yaml``, the video (file or frames folder) and
``groundtruth.h5``, and turn a bundle into the ``scene`` artefact of docs/ARCHITECTURE.md.

A bundle is a folder::

    scene/
      camera.yaml        see CAMERA_KEYS and docs/scenes.md
      video.mp4 | video.avi | frames/000000.png ...   (or any path named by ``video:``)
      groundtruth.h5     optional

``camera.yaml`` (all lengths in metres, pixels for image quantities)::

    name: my_clip                 # optional, default: the folder name
    video: ../clips/swing.mp4     # optional, relative to this file; default: video.mp4, video.avi or frames/
    fps: 29.97                    # optional for a video file (read from it); required for frames/
    width: 354                    # optional, checked against the video
    height: 492
    focal_px: 700                 # or K: [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]; omit both for a guess
    distortion: [k1, k2, p1, p2, k3]   # optional; undone at load (OpenCV model)
    static_camera: true           # optional, default true unless per-frame extrinsics vary
    ground:                       # required unless extrinsics are given
      ref_frame: 0
      points:                     # four or more, not three on a line
        - {image: [u, v], ground: [X, Y]}
    extrinsics:                   # optional (synthetic scenes): per frame R (row-major, 9) then t (3)
      - [r00, r01, r02, r10, r11, r12, r20, r21, r22, t0, t1, t2]
    horizon_v: 188                # no ground points: the horizon row at the centre column, pixels
    camera_height_m: 1.35         #   and the camera height; with focal_px they fix the ground plane,
    stature_m: 1.70               #   any of them missing is estimated from the person (read_bundle)
    person: {frame: 0, box: [u0, v0, u1, v1]}   # optional: the target person in one frame

Errors in the bundle raise :class:`BundleError` naming the file and the fix; nothing is returned.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from keypose_flow.lazy import h5py
import numpy as np
import yaml

from .. import textio
from ..camera import ground_homography, intrinsics, normalize_homography

__all__ = ["BundleError", "CameraSpec", "CAMERA_KEYS", "read_camera_yaml", "write_camera_yaml",
           "read_video", "frame_files", "count_frames", "write_frames", "ground_homography_from_points", "read_groundtruth",
           "write_groundtruth", "read_bundle", "write_bundle", "guess_focal", "find_video",
           "GROUNDTRUTH_KEYS"]

log = logging.getLogger(__name__)

CAMERA_KEYS = ("name", "video", "fps", "width", "height", "focal_px", "K", "distortion",
               "static_camera", "ground", "extrinsics", "horizon_v", "camera_height_m", "stature_m",
               "person")
GROUND_KEYS = ("ref_frame", "points")
GROUNDTRUTH_KEYS = ("markers", "marker_names", "root_pos", "heading", "root", "key_frames",
                    "key_names", "R", "t", "K", "H_ground", "background", "person_mask",
                    "activity", "trial")
_PER_FRAME = ("markers", "root_pos", "heading", "root", "R", "t", "K", "H_ground", "background",
              "person_mask", "person_box", "joints")
_IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


class BundleError(textio.InputError):
    """A scene bundle is missing, unreadable or inconsistent (the message says where and how to fix).

    An input error (:class:`keypose_flow.textio.InputError`, a ``ValueError``): the engine reports it
    in one line with exit code 2."""


#: a camera.yaml larger than this is refused (bytes; per-frame extrinsics of a long video fit)
MAX_CAMERA_YAML_BYTES = 64 << 20
#: keys of camera.yaml that must be plain numbers when present (checked before parsing)
_NUMBER_KEYS = ("fps", "width", "height", "focal_px", "horizon_v", "camera_height_m", "stature_m")


@dataclass
class CameraSpec:
    """Parsed ``camera.yaml``.

    Attributes
    ----------
    path : Path
        The yaml file.
    name : str
    video : Path or None
        Resolved video path (file or frames folder), None when not named and not found.
    fps : float or None
    width, height : int or None
    K : ndarray of shape (3, 3) or None
        Given intrinsics (None: built from ``focal_px`` or a guess, once the image size is known).
    focal_px : float or None
    focal_guessed : bool
        Neither K nor focal_px was given (:func:`guess_focal`).
    distortion : ndarray of shape (k,) or None
    static_camera : bool or None
    ref_frame : int
    image_points : ndarray of shape (N, 2) or None
    ground_points : ndarray of shape (N, 2) or None
    extrinsics_R : ndarray of shape (T, 3, 3) or None
    extrinsics_t : ndarray of shape (T, 3) or None
    horizon_v : float or None
        Row (pixels) where the horizon crosses the image's centre column (no ground points: with
        ``focal_px`` and ``camera_height_m`` it fixes the ground plane, see
        :func:`keypose_flow.calibration.camera_from_horizon`).
    camera_height_m : float or None
        Camera height above the ground, metres.
    stature_m : float or None
        The person's height, metres (the scale of a camera estimated from the person; default 1.70).
    person : dict or None
        ``{"frame": int, "box": [u0, v0, u1, v1]}``: the target person in one frame.
    """

    path: Path
    name: str
    video: Path | None
    fps: float | None
    width: int | None
    height: int | None
    K: np.ndarray | None
    focal_px: float | None
    focal_guessed: bool
    distortion: np.ndarray | None
    static_camera: bool | None
    ref_frame: int
    image_points: np.ndarray | None
    ground_points: np.ndarray | None
    extrinsics_R: np.ndarray | None
    extrinsics_t: np.ndarray | None
    horizon_v: float | None = None
    camera_height_m: float | None = None
    stature_m: float | None = None
    person: dict | None = None

    @property
    def has_ground(self) -> bool:
        """The ground plane is given (ground points or per-frame extrinsics)."""
        return self.image_points is not None or self.extrinsics_R is not None

    def partial_camera(self) -> dict[str, float]:
        """What a camera.yaml without ground points says about the camera: any of ``focal_px`` (from
        ``focal_px`` or K's fx), ``horizon_v``, ``camera_height_m`` (the ``partial`` of
        :func:`keypose_flow.calibration.estimate_camera`)."""
        out: dict[str, float] = {}
        if self.K is not None:
            out["focal_px"] = float(self.K[0, 0])
        elif self.focal_px is not None:
            out["focal_px"] = float(self.focal_px)
        if self.horizon_v is not None:
            out["horizon_v"] = float(self.horizon_v)
        if self.camera_height_m is not None:
            out["camera_height_m"] = float(self.camera_height_m)
        return out


def guess_focal(width: int, height: int) -> float:
    """Focal-length guess when none is given: the longer image side in pixels (a 53 degree field of
    view across it, typical of phone and consumer cameras)."""
    return float(max(width, height))


def find_video(folder: Path) -> Path | None:
    """The default video of a bundle folder: ``video.mp4``, ``video.avi``, ``video.mov`` or ``frames/``."""
    for name in ("video.mp4", "video.avi", "video.mov", "video.mkv"):
        if (folder / name).is_file():
            return folder / name
    if (folder / "frames").is_dir():
        return folder / "frames"
    return None


def _bundle_paths(path: str | Path) -> tuple[Path, Path]:
    p = Path(path)
    if p.is_dir():
        y = p / "camera.yaml"
    else:
        y = p
    if not y.exists():
        raise BundleError(f"scene bundle: {y} not found; a bundle is a folder with camera.yaml "
                          f"(see docs/scenes.md), or pass the camera.yaml path itself")
    _precheck_camera_yaml(y)
    return y.parent, y


def _precheck_camera_yaml(y: Path) -> None:
    """Refuse a camera.yaml that cannot be parsed safely, before it is parsed: not a regular file,
    too large, not UTF-8, a YAML syntax error, a YAML bomb, not a mapping, or a number key holding
    something else (``width: [1, 2]``)."""
    try:
        text = textio.read_text(y, "camera.yaml", MAX_CAMERA_YAML_BYTES)
        doc = textio.load_yaml(text, y, yaml.SafeLoader, max_nodes=20_000_000, max_chars=200_000_000,
                               max_depth=20)
    except textio.TextInputError as e:
        raise BundleError(str(e)) from None
    if not isinstance(doc, dict):
        raise BundleError(f"{y}: expected a mapping of keys {', '.join(CAMERA_KEYS)}, got "
                          f"{type(doc).__name__}; see docs/scenes.md")
    for k in _NUMBER_KEYS:
        v = doc.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise BundleError(f"{y}: '{k}' must be a number, got {textio.short(v, 60)}; write e.g. '{k}: 25'")
        if isinstance(v, float) and not np.isfinite(v):
            raise BundleError(f"{y}: '{k}' must be finite, got {v}")
        if k in ("width", "height") and v is not None and (v != int(v) or v <= 0):
            raise BundleError(f"{y}: '{k}' must be a positive whole number of pixels, got {v}")
    g = doc.get("ground")
    if isinstance(g, dict) and g.get("ref_frame") is not None:
        r = g["ref_frame"]
        if isinstance(r, bool) or not isinstance(r, int):
            raise BundleError(f"{y}: ground.ref_frame must be a frame number (an integer), got "
                              f"{textio.short(r, 60)}")
        if r < 0:
            raise BundleError(f"{y}: ground.ref_frame is {r}; frame numbers start at 0")


def _floats(x: Any, shape: tuple, what: str, where: Path) -> np.ndarray:
    try:
        a = np.asarray(x, float)
    except (TypeError, ValueError):
        raise BundleError(f"{where}: {what} must be numbers, got {x!r}") from None
    if shape and (a.ndim != len(shape) or any(s not in (-1, d) for s, d in zip(shape, a.shape))):
        raise BundleError(f"{where}: {what} must have shape {shape} (-1 = any), got {a.shape}")
    if not np.isfinite(a).all():
        raise BundleError(f"{where}: {what} contains NaN or infinity")
    return a


def read_camera_yaml(path: str | Path) -> CameraSpec:
    """Parse and validate a ``camera.yaml`` (the bundle folder or the file itself).

    Raises
    ------
    BundleError
        Unknown keys, malformed numbers, degenerate ground points, ground points outside the image
        (when ``width`` and ``height`` are given). A camera.yaml without ground points and extrinsics
        is accepted here (a partial camera: ``focal_px``, ``horizon_v``, ``camera_height_m``);
        :func:`read_bundle` completes it.
    """
    folder, y = _bundle_paths(path)
    try:
        doc = yaml.safe_load(y.read_text())
    except yaml.YAMLError as e:
        raise BundleError(f"{y}: not valid YAML ({e})") from None
    if not isinstance(doc, dict):
        raise BundleError(f"{y}: expected a mapping of keys {CAMERA_KEYS}")
    unknown = sorted(set(doc) - set(CAMERA_KEYS))
    if unknown:
        raise BundleError(f"{y}: unknown key(s) {unknown}; allowed keys are {list(CAMERA_KEYS)}")
    name = str(doc.get("name", folder.name))
    video = None
    if doc.get("video") is not None:
        video = Path(str(doc["video"]))
        if not video.is_absolute():
            video = (folder / video)
    else:
        video = find_video(folder)
    fps = None if doc.get("fps") is None else float(_floats(doc["fps"], (), "fps", y))
    if fps is not None and fps <= 0:
        raise BundleError(f"{y}: fps must be positive, got {fps}")
    width = None if doc.get("width") is None else int(doc["width"])
    height = None if doc.get("height") is None else int(doc["height"])
    if "K" in doc and "focal_px" in doc:
        raise BundleError(f"{y}: give either K or focal_px, not both")
    K = None
    if doc.get("K") is not None:
        K = _floats(doc["K"], (3, 3), "K", y)
        if K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-9 or np.any(K[2, :2] != 0):
            raise BundleError(f"{y}: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0")
    focal = None
    if doc.get("focal_px") is not None:
        focal = float(_floats(doc["focal_px"], (), "focal_px", y))
        if focal <= 0:
            raise BundleError(f"{y}: focal_px must be positive, got {focal}")
    dist = None if doc.get("distortion") is None else _floats(doc["distortion"], (-1,), "distortion", y)
    if dist is not None and len(dist) not in (4, 5, 8, 12, 14):
        raise BundleError(f"{y}: distortion needs 4, 5, 8, 12 or 14 OpenCV coefficients, got {len(dist)}")
    static = None if doc.get("static_camera") is None else bool(doc["static_camera"])

    ref_frame, ipts, gpts = 0, None, None
    g = doc.get("ground")
    if g is not None:
        if not isinstance(g, dict):
            raise BundleError(f"{y}: 'ground' must be a mapping with keys {GROUND_KEYS}")
        bad = sorted(set(g) - set(GROUND_KEYS))
        if bad:
            raise BundleError(f"{y}: unknown key(s) {bad} under 'ground'; allowed: {list(GROUND_KEYS)}")
        ref_frame = int(g.get("ref_frame", 0))
        pts = g.get("points")
        if not isinstance(pts, list) or not all(isinstance(p, dict) and set(p) == {"image", "ground"}
                                                 for p in pts):
            raise BundleError(f"{y}: ground.points must be a list of {{image: [u, v], ground: [X, Y]}}")
        ipts = _floats([p["image"] for p in pts], (-1, 2), "ground.points image", y)
        gpts = _floats([p["ground"] for p in pts], (-1, 2), "ground.points ground", y)
    eR = et = None
    if doc.get("extrinsics") is not None:
        e = _floats(doc["extrinsics"], (-1, 12), "extrinsics", y)
        eR, et = e[:, :9].reshape(-1, 3, 3), e[:, 9:]
        orth = np.abs(np.einsum("tij,tkj->tik", eR, eR) - np.eye(3)).max()
        if orth > 1e-5:
            raise BundleError(f"{y}: extrinsics rotations are not orthonormal (error {orth:.2g})")
    hv = None if doc.get("horizon_v") is None else float(_floats(doc["horizon_v"], (), "horizon_v", y))
    ch = None
    if doc.get("camera_height_m") is not None:
        ch = float(_floats(doc["camera_height_m"], (), "camera_height_m", y))
        if ch <= 0:
            raise BundleError(f"{y}: camera_height_m must be positive metres above the ground, got {ch}")
    st = None
    if doc.get("stature_m") is not None:
        st = float(_floats(doc["stature_m"], (), "stature_m", y))
        if not 0.5 <= st <= 2.6:
            raise BundleError(f"{y}: stature_m is the person's height in metres (0.5-2.6), got {st}")
    person = None
    if doc.get("person") is not None:
        pr = doc["person"]
        if not isinstance(pr, dict) or set(pr) != {"frame", "box"}:
            raise BundleError(f"{y}: 'person' must be {{frame: N, box: [u0, v0, u1, v1]}} (pixels, one frame)")
        if isinstance(pr["frame"], bool) or not isinstance(pr["frame"], int) or pr["frame"] < 0:
            raise BundleError(f"{y}: person.frame must be a frame number >= 0, got {pr['frame']!r}")
        box = _floats(pr["box"], (4,), "person.box", y)
        if not (box[2] > box[0] and box[3] > box[1]):
            raise BundleError(f"{y}: person.box must be [u0, v0, u1, v1] with u1 > u0 and v1 > v0, got "
                              f"{box.tolist()}")
        person = {"frame": int(pr["frame"]), "box": box}
    if ipts is not None and width is not None and height is not None:
        _check_points_inside(ipts, width, height, str(y))
    if ipts is not None:
        ground_homography_from_points(ipts, gpts, where=str(y))  # validates now
    return CameraSpec(y, name, video, fps, width, height, K, focal, K is None and focal is None, dist,
                      static, ref_frame, ipts, gpts, eR, et, hv, ch, st, person)


def _check_points_inside(ipts: np.ndarray, width: int, height: int, where: str) -> None:
    """Ground points must lie in the image (a point outside is a typo or another image size)."""
    for i, (u, v) in enumerate(np.asarray(ipts, float)):
        if not (-0.5 <= u <= width - 0.5 and -0.5 <= v <= height - 0.5):
            raise BundleError(f"{where}: ground.points[{i}] image [{u:g}, {v:g}] is outside the "
                              f"{width}x{height} image (u in -0.5..{width - 0.5}, v in -0.5..{height - 0.5}); "
                              f"check the point or the image size")


def _resolve_K(spec: CameraSpec, width: int, height: int) -> np.ndarray:
    if spec.K is not None:
        return np.array(spec.K, float)
    f = spec.focal_px if spec.focal_px is not None else guess_focal(width, height)
    if spec.focal_px is None:
        log.warning("%s: no K or focal_px; guessing a focal length of %.0f px from the image size",
                    spec.path, f)
    return intrinsics(f, width, height)


def _collinear(pts: np.ndarray, tol: float) -> bool:
    """True when some three of four points (or all of more) lie on a line, relative tolerance tol."""
    c = pts - pts.mean(axis=0)
    scale = np.sqrt((c ** 2).sum(axis=1).mean()) + 1e-12
    c = c / scale
    sv = np.linalg.svd(c, compute_uv=False)
    if len(sv) < 2 or sv[1] < tol * np.sqrt(len(pts)):
        return True
    if len(pts) == 4:
        for i in range(4):
            q = np.delete(c, i, axis=0)
            e1, e2 = q[1] - q[0], q[2] - q[0]
            area = 0.5 * abs(e1[0] * e2[1] - e1[1] * e2[0])
            if area < tol:
                return True
    return False


def ground_homography_from_points(image_points: np.ndarray, ground_points: np.ndarray,
                                  where: str = "ground points", max_rms_px: float = 4.0
                                  ) -> np.ndarray:
    """Ground (X, Y, 1) -> pixels homography from point pairs (``cv2.findHomography``).

    Parameters
    ----------
    image_points : ndarray of shape (N, 2)
        Pixels (u, v) in the reference frame.
    ground_points : ndarray of shape (N, 2)
        Ground coordinates, metres.
    where : str
        Named in error messages.
    max_rms_px : float
        With more than four points, the largest accepted RMS residual, pixels.

    Returns
    -------
    H : ndarray of shape (3, 3)
        ``H[2, 2] == 1``.

    Raises
    ------
    BundleError
        Fewer than four points, duplicates, three points on a line (four-point case) or all on a
        line, points that no camera can see consistently, or a residual above ``max_rms_px``.
    """
    import cv2  # lazy: reading a cached scene never needs OpenCV
    ip = np.asarray(image_points, float)
    gp = np.asarray(ground_points, float)
    if ip.ndim != 2 or ip.shape[1] != 2 or gp.shape != ip.shape:
        raise BundleError(f"{where}: need matching (N, 2) image and ground points, got {ip.shape} "
                          f"and {gp.shape}")
    if len(ip) < 4:
        raise BundleError(f"{where}: need at least four ground points, got {len(ip)}")
    for pts, what in ((gp, "ground"), (ip, "image")):
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e9
        if d.min() < 1e-6:
            raise BundleError(f"{where}: two {what} points coincide; give four or more distinct points")
        if _collinear(pts, 1e-3):
            raise BundleError(f"{where}: the {what} points are degenerate (three of four, or all, on "
                              f"a line); spread them over a quadrilateral on the ground")
    H, _ = cv2.findHomography(gp, ip, 0)
    if H is None or not np.isfinite(H).all() or abs(np.linalg.det(H)) < 1e-12 * np.abs(H).max() ** 3:
        raise BundleError(f"{where}: no homography fits these points; check their order and values")
    w = np.c_[gp, np.ones(len(gp))] @ H[2]
    if not (np.all(w > 0) or np.all(w < 0)):
        raise BundleError(f"{where}: the points straddle the horizon (no camera sees them all in "
                          f"front); check that image and ground points are listed in the same order")
    if abs(H[2, 2]) > 1e-12:
        H = normalize_homography(H)
    from ..camera import apply_homography
    res = np.sqrt(np.mean(np.sum((apply_homography(H, gp) - ip) ** 2, axis=1)))
    if len(ip) > 4 and res > max_rms_px:
        raise BundleError(f"{where}: the ground points disagree with any homography (RMS residual "
                          f"{res:.1f} px > {max_rms_px} px); check for a mistyped point")
    return H


def write_camera_yaml(path: str | Path, *, fps: float, width: int, height: int, K: np.ndarray,
                      name: str, video: str | None = None, static_camera: bool | None = None,
                      ref_frame: int = 0, image_points: np.ndarray | None = None,
                      ground_points: np.ndarray | None = None, R: np.ndarray | None = None,
                      t: np.ndarray | None = None, distortion: np.ndarray | None = None) -> None:
    """Write a ``camera.yaml`` (deterministic text: same inputs, same bytes)."""
    doc: dict[str, Any] = {"name": name}
    if video is not None:
        doc["video"] = video
    doc.update({"fps": float(fps), "width": int(width), "height": int(height),
                "K": [[float(v) for v in row] for row in np.asarray(K, float)]})
    if distortion is not None:
        doc["distortion"] = [float(v) for v in distortion]
    if static_camera is not None:
        doc["static_camera"] = bool(static_camera)
    if image_points is not None:
        doc["ground"] = {"ref_frame": int(ref_frame), "points": [
            {"image": [round(float(a), 4), round(float(b), 4)],
             "ground": [round(float(c), 4), round(float(d), 4)]}
            for (a, b), (c, d) in zip(np.asarray(image_points), np.asarray(ground_points))]}
    if R is not None:
        rows = np.concatenate([np.asarray(R).reshape(-1, 9), np.asarray(t).reshape(-1, 3)], axis=1)
        doc["extrinsics"] = [[float(f"{v:.10g}") for v in r] for r in rows]
    text = yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=200)
    Path(path).write_text(text)


_MAGIC = ((b"\x89PNG\r\n\x1a\n", "a PNG image"), (b"\xff\xd8\xff", "a JPEG image"), (b"GIF8", "a GIF image"),
          (b"BM", "a BMP image"), (b"II*\x00", "a TIFF image"), (b"MM\x00*", "a TIFF image"))


def _natural_key(p: Path) -> tuple:
    """Sort key: numbers in a name compare as numbers (``2.png`` before ``10.png``)."""
    import re
    return tuple((0, int(t), t) if t.isdigit() else (1, 0, t) for t in re.split(r"(\d+)", p.name))


def frame_files(folder: str | Path) -> list[Path]:
    """The image files of a frames folder in natural numeric order (``1, 2, 10``, not ``1, 10, 2``).

    When every name ends in a number, the numbers must run without gaps or repeats: a gap would
    silently close up and shift every later frame in time. This is an error, not a warning.

    Raises
    ------
    BundleError
        No images; a number missing (named, with how many are missing) or repeated (``1.png`` and
        ``01.png``).
    """
    import re
    p = Path(folder)
    files = sorted((f for f in p.iterdir() if f.suffix.lower() in _IMAGE_EXT and not f.name.startswith(".")),
                   key=_natural_key)
    if not files:
        raise BundleError(f"{p}: the frames folder holds no images ({', '.join(_IMAGE_EXT)})")
    nums = [re.search(r"(\d+)$", f.stem) for f in files]
    if all(nums):
        n = [int(m.group(1)) for m in nums]
        for a, b, fa, fb in zip(n, n[1:], files, files[1:]):
            if b == a:
                raise BundleError(f"{p}: {fa.name} and {fb.name} have the same frame number {a}; keep one")
            if b != a + 1:
                raise BundleError(f"{p}: frame numbering has a gap: {fa.name} is followed by {fb.name} "
                                  f"({b - a - 1} frame(s) missing from {a + 1}); renumber the frames or add "
                                  f"the missing ones (a gap would shift every later frame in time)")
    return files


def _sniff_image(p: Path) -> str | None:
    """What image format a file named like a video really is (None when it is not an image)."""
    try:
        with open(p, "rb") as f:
            head = f.read(16)
    except OSError:
        return None
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        return "a WebP image"
    for magic, what in _MAGIC:
        if head.startswith(magic):
            return what
    return None


def count_frames(path: str | Path) -> int | None:
    """Frames in a video file or frames folder without decoding them (None when unknown)."""
    import cv2  # lazy: reading a cached scene never needs OpenCV
    p = Path(path)
    if p.is_dir():
        return len(frame_files(p))
    cap = cv2.VideoCapture(str(p))
    try:
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if cap.isOpened() else 0
    finally:
        cap.release()
    return n if n > 0 else None


def read_video(path: str | Path, start: int = 0, stop: int | None = None, step: int = 1, allocate=None
               ) -> tuple[np.ndarray, float | None]:
    """Frames of a video file or a frames folder.

    Parameters
    ----------
    path : path
        A video file OpenCV can decode, or a folder of images in natural numeric order
        (:func:`frame_files`: numbered names must not have gaps).
    start, stop, step : int
        Frame selection (``stop`` exclusive, None for the end).
    allocate : callable, optional
        ``allocate(shape, dtype)`` returning the (T, H, W, 3) array the frames are written into in order,
        e.g. a stage's ``Context.allocate`` (a long clip's frames then go to its spool file, never all in
        memory). T is the folder's count or the container's frame count; when the container's count
        was wrong the frames are copied once into an array of the decoded count (block by block). A
        container without a count gathers the frames in memory, as without ``allocate``.

    Returns
    -------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    fps : float or None
        From the container (None for a frames folder or when the container has none).

    Raises
    ------
    BundleError
        Missing, unreadable or empty video, an image named like a video, frames of different sizes,
        a gap in the numbering of a frames folder, an empty selection.
    """
    import cv2  # lazy: reading a cached scene never needs OpenCV
    p = Path(path)
    if step < 1 or start < 0:
        raise BundleError(f"read_video: need start >= 0 and step >= 1, got start={start}, step={step}")
    if stop is not None and stop <= start:
        raise BundleError(f"{p}: frame selection start={start} stop={stop} selects no frame (stop is the "
                          f"frame after the last one; -1 or none: to the end)")
    if p.is_dir():
        files = frame_files(p)
        sel = files[start:stop:step]
        if not sel:
            raise BundleError(f"{p}: frame selection start={start} stop={stop} step={step} is empty "
                              f"({len(files)} frames)")
        out = _Frames(len(sel), allocate)
        for f in sel:
            if not f.is_file():
                raise BundleError(f"{f}: not a regular file")
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise BundleError(f"{f}: unreadable image (damaged, or not the format its name says)")
            if out.shape is not None and img.shape != out.shape:
                raise BundleError(f"{f}: size {img.shape[:2]} differs from the first frame's "
                                  f"{out.shape[:2]}")
            out.append(img)
        return out.array(), None
    if p.exists() and not p.is_file():
        raise BundleError(f"{p}: the video is not a regular file (a FIFO or device?); give a video file or "
                          f"a frames folder")
    if not p.is_file():
        raise BundleError(f"{p}: video not found; set 'video:' in camera.yaml (relative to it) or the "
                          f"stage's 'video' parameter")
    if p.stat().st_size == 0:
        raise BundleError(f"{p}: the video file is empty (0 bytes)")
    img_kind = _sniff_image(p)
    if img_kind is not None:
        raise BundleError(f"{p}: is {img_kind}, not a video; put the frames as images in a folder "
                          f"(frames/000000.png, ...) and name that folder as the video")
    cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            raise BundleError(f"{p}: OpenCV cannot open this video (unknown codec or not a video)")
        backend = cap.getBackendName() if hasattr(cap, "getBackendName") else ""
        if backend == "CV_IMAGES":
            raise BundleError(f"{p}: OpenCV reads this file as an image sequence ({backend}), not a video; "
                              f"put image frames in a folder instead")
        fps = cap.get(cv2.CAP_PROP_FPS)
        total = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)     # the container's count: a hint only
        end = total if stop is None else min(stop, total)
        out = _Frames(len(range(start, end, step)) if total > 0 else 0, allocate)
        i = 0
        while stop is None or i < stop:
            ok, img = cap.read()
            if not ok:
                break
            if i >= start and (i - start) % step == 0:
                out.append(img)
            i += 1
    finally:
        cap.release()
    if i == 0:
        raise BundleError(f"{p}: the video is empty or unreadable (no frame decoded)")
    if not out.n:
        raise BundleError(f"{p}: frame selection start={start} stop={stop} step={step} is empty "
                          f"({i} frames read)")
    return out.array(), (float(fps) if fps and np.isfinite(fps) and fps > 0 else None)


class _Frames:
    """Decoded frames gathered into one array allocated for the expected count (one copy of the clip in
    memory, not a list of frames and then their stack); frames beyond the count, or of another size, go
    to a list joined at the end (as ``np.stack`` of all of them would; the same array either way). With
    ``allocate`` the array is the one it returns (e.g. a spool on disk)."""

    def __init__(self, expected: int, allocate=None):
        self.expected = max(int(expected), 0)
        self.allocate = allocate
        self.buf: Any = None
        self.more: list[np.ndarray] = []
        self.n = 0
        self.shape: tuple | None = None

    def append(self, img: np.ndarray) -> None:
        if self.shape is None:
            self.shape = img.shape
            if self.expected:
                try:  # the container's count is a hint: a variable-frame-rate clip may over-report it
                    shape = (self.expected,) + img.shape
                    self.buf = np.empty(shape, img.dtype) if self.allocate is None else self.allocate(shape, img.dtype)
                except (MemoryError, ValueError):
                    self.buf = None  # an absurd count: gather the frames in the list instead
        if self.buf is not None and not self.more and self.n < len(self.buf) and img.shape == self.buf.shape[1:] \
                and img.dtype == self.buf.dtype:
            self.buf[self.n] = img
        else:
            self.more.append(img)
        self.n += 1

    def array(self) -> Any:
        k = self.n - len(self.more)                     # frames in the buffer
        if self.buf is None or k == 0:
            if self.allocate is None or not self.more:
                return np.stack(self.more)
            out = self.allocate((len(self.more),) + self.more[0].shape, self.more[0].dtype)
            for i, img in enumerate(self.more):
                out[i] = img
            return out
        if not self.more and k == len(self.buf):
            return self.buf
        if self.allocate is None:
            return self.buf[:k].copy() if not self.more else np.stack(list(self.buf[:k]) + self.more)
        # the container's count was wrong: one copy into an array of the decoded count, a block at a time
        if any(img.shape != self.buf.shape[1:] for img in self.more):
            return np.stack(list(self.buf[:k]) + self.more)     # frames of another size: np.stack's error
        out = self.allocate((self.n,) + tuple(self.buf.shape[1:]), self.buf.dtype)
        for a in range(0, k, 64):
            out[a:min(a + 64, k)] = np.asarray(self.buf[a:min(a + 64, k)])
        for i, img in enumerate(self.more):
            out[k + i] = img
        return out


def write_frames(folder: str | Path, frames: np.ndarray) -> None:
    """Write frames as ``000000.png`` ... (lossless, deterministic bytes)."""
    import cv2  # lazy: reading a cached scene never needs OpenCV
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(frames):
        if not cv2.imwrite(str(folder / f"{i:06d}.png"), f, [cv2.IMWRITE_PNG_COMPRESSION, 3]):
            raise OSError(f"write_frames: could not write {folder / f'{i:06d}.png'}")


def _write_video(path: Path, frames: np.ndarray, fps: float) -> None:
    import cv2  # lazy: reading a cached scene never needs OpenCV
    fourcc = {".avi": "FFV1", ".mp4": "mp4v"}[path.suffix.lower()]
    h, w = frames.shape[1:3]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps), (w, h))
    if not vw.isOpened():
        raise OSError(f"_write_video: OpenCV cannot write {path} with codec {fourcc}; use frames/")
    for f in frames:
        vw.write(f)
    vw.release()


def write_groundtruth(path: str | Path, gt: dict[str, Any]) -> None:
    """Write ``groundtruth.h5``: arrays as datasets (images gzip-compressed), strings as attributes.

    No timestamps are stored, so the same content gives the same bytes.
    """
    with h5py.File(path, "w", track_order=False) as f:
        for k in sorted(gt):
            v = gt[k]
            if v is None:
                continue
            if isinstance(v, str):
                f.attrs[k] = v
                continue
            a = np.asarray(v)
            if a.dtype.kind in "US":
                f.create_dataset(k, data=np.char.encode(a.astype(str), "utf-8"), track_times=False)
                f[k].attrs["kind"] = "str"
            elif (a.dtype == np.uint8 and a.ndim >= 3) or (a.dtype == bool and a.ndim == 3):   # images, masks
                chunks = (1,) + a.shape[1:]
                f.create_dataset(k, data=a, compression="gzip", compression_opts=4, chunks=chunks,
                                 shuffle=False, track_times=False)
            else:
                f.create_dataset(k, data=a, track_times=False)


def read_groundtruth(path: str | Path) -> dict[str, Any]:
    """Read ``groundtruth.h5`` back into a dict (strings as numpy ``str_`` arrays / python str)."""
    out: dict[str, Any] = {}
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise BundleError(f"{path}: not a readable HDF5 file ({e})") from None
    with f:
        for k, v in f.attrs.items():
            out[k] = v.decode() if isinstance(v, bytes) else str(v) if isinstance(v, np.str_) else v
        for k in f:
            d = f[k]
            if d.attrs.get("kind") == "str":
                out[k] = np.char.decode(d[()], "utf-8").astype(str)
            else:
                out[k] = d[()]
    return out


def write_bundle(folder: str | Path, frames: np.ndarray, fps: float, K: np.ndarray, *, name: str,
                 static_camera: bool, ref_frame: int = 0, image_points: np.ndarray | None = None,
                 ground_points: np.ndarray | None = None, R: np.ndarray | None = None,
                 t: np.ndarray | None = None, groundtruth: dict[str, Any] | None = None,
                 video_format: str = "png") -> Path:
    """Write a scene bundle.

    Parameters
    ----------
    folder : path
        Created if needed.
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
    fps : float
    K : ndarray of shape (3, 3)
    name : str
    static_camera : bool
    ref_frame : int
    image_points, ground_points : ndarray of shape (N, 2), optional
        The ground plane in ``ref_frame`` (pixels, metres).
    R, t : ndarray of shape (T, 3, 3), (T, 3), optional
        Per-frame extrinsics.
    groundtruth : dict, optional
        Written to ``groundtruth.h5`` (keys of GROUNDTRUTH_KEYS and extras).
    video_format : {"png", "avi", "mp4"}
        ``png``: a ``frames/`` folder (lossless, byte-deterministic); ``avi``: FFV1 (lossless);
        ``mp4``: mp4v (lossy).

    Returns
    -------
    Path of the folder.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[3] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"write_bundle: frames must be (T, H, W, 3) uint8, got {frames.shape} {frames.dtype}")
    if video_format == "png":
        write_frames(folder / "frames", frames)
        video = "frames"
    elif video_format in ("avi", "mp4"):
        video = f"video.{video_format}"
        _write_video(folder / video, frames, fps)
    else:
        raise ValueError(f"write_bundle: video_format must be png, avi or mp4, got {video_format!r}")
    write_camera_yaml(folder / "camera.yaml", fps=fps, width=frames.shape[2], height=frames.shape[1],
                      K=K, name=name, video=video, static_camera=static_camera, ref_frame=ref_frame,
                      image_points=image_points, ground_points=ground_points, R=R, t=t)
    if groundtruth is not None:
        write_groundtruth(folder / "groundtruth.h5", groundtruth)
    return folder


def _check_ref_frame(spec: CameraSpec, vpath: Path, start: int, n_read: int, step: int) -> None:
    """ground.ref_frame must be a frame of the video (0 <= ref_frame < its number of frames)."""
    if spec.image_points is None:
        return
    r = spec.ref_frame
    if r < 0:
        raise BundleError(f"{spec.path}: ground.ref_frame is {r}; frame numbers start at 0")
    total = count_frames(vpath)
    if total is None:
        return
    if r >= total:
        raise BundleError(f"{spec.path}: ground.ref_frame {r} is beyond the video, which has {total} frames "
                          f"(0..{total - 1}); give the frame in which the ground points were marked")


def _scale_matrix(s: float) -> np.ndarray:
    """Pixel -> pixel map of a resize by s (pixel centres: u' = s (u + 0.5) - 0.5)."""
    return np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])


def _camera_without_ground(spec: CameraSpec, frames: np.ndarray, K: np.ndarray, static: bool | None,
                           from_person: bool) -> tuple[np.ndarray, np.ndarray, int, bool, dict | None]:
    """K, H_ground_ref, ref_frame, static and the estimate's summary of a camera.yaml without ground
    points: focal length + ``horizon_v`` + ``camera_height_m`` fix the ground plane (no roll, frame 0 of
    the selection); with any of them missing, the rest is estimated from the person's boxes
    (:func:`keypose_flow.calibration.estimate_camera`, stature ``stature_m`` or 1.70 m), or refused."""
    from ..calibration.geometry import level_rotation
    T, H0, W0 = frames.shape[:3]
    partial = spec.partial_camera()
    missing = [k for k in ("focal_px", "horizon_v", "camera_height_m") if k not in partial]
    if not missing:
        pitch = float(np.arctan((K[1, 2] - partial["horizon_v"]) / K[1, 1]))
        R = level_rotation(pitch, 0.0)
        t = -R @ np.array([0.0, 0.0, partial["camera_height_m"]])
        return K, normalize_homography(ground_homography(K, R, t)), 0, \
            True if static is None else bool(static), None
    what = (f"{spec.path}: needs 'ground' (four or more image points with their ground X, Y in metres in one "
            f"reference frame), per-frame 'extrinsics', or focal_px + horizon_v + camera_height_m "
            f"(missing: {', '.join(missing)})")
    if not from_person:
        raise BundleError(what + "; or let the camera be estimated from the person (keypose-flow calibrate)")
    from ..calibration import estimate_camera
    from ..calibration.auto import person_measurements
    from ..persons import track_person
    log.warning("%s: no ground points and no %s: estimating the camera from the person", spec.path,
                ", ".join(missing))
    hint = None
    if spec.person is not None:
        hint = (int(spec.person["frame"]), np.asarray(spec.person["box"], float))
    track = track_person(frames, hint=hint)
    if not track.success:
        raise BundleError(f"{what}; no person was found to estimate the camera from ({track.message})")
    if static is None:
        static = bool(track.static)
    H_pair, axes = person_measurements(frames, track.boxes, bool(static))
    stature = spec.stature_m if spec.stature_m is not None else 1.70
    est = estimate_camera(track.boxes, W0, H0, stature_m=stature, static=bool(static), H_pair=H_pair,
                          partial=partial, assume_focal_px=guess_focal(W0, H0) if spec.focal_guessed else None,
                          axes=axes)
    if not est.success:
        raise BundleError(f"{what}; estimating the camera from the person failed: {est.message}")
    log.warning("%s: camera estimated from the person: %s", spec.path, est.message)
    summary = {"f_px": float(est.f_px), "horizon_v": float(est.horizon_v),
               "camera_height_m": float(est.camera_height_m), "stature_m": float(stature),
               "assumed": ",".join(est.assumed), "given": ",".join(est.given), "message": str(est.message)}
    return np.asarray(est.K, float), np.asarray(est.H_ground_ref, float), int(est.ref_frame), bool(static), summary


def read_bundle(path: str | Path, video: str | Path | None = None, start: int = 0,
                stop: int | None = None, step: int = 1, scale: float = 1.0,
                groundtruth: bool = True, camera_from_person: bool = True) -> dict[str, Any]:
    """Load a bundle as the ``scene`` artefact (docs/ARCHITECTURE.md).

    Parameters
    ----------
    path : path
        Bundle folder or its ``camera.yaml``.
    video : path, optional
        Overrides the video named in ``camera.yaml``.
    start, stop, step : int
        Frame selection; fps becomes ``fps / step`` and the ground truth is sliced alike.
    scale : float
        Resize factor of the frames (K, homographies and ground truth follow).
    groundtruth : bool
        Load ``groundtruth.h5`` when present.
    camera_from_person : bool
        A camera.yaml without ground points or extrinsics that does not give all of focal length,
        ``horizon_v`` and ``camera_height_m``: estimate the rest from the person's boxes (the person is
        tracked in the selected frames; ``stature_m`` sets the scale) and record ``camera_estimate``;
        False: refuse such a camera.yaml.

    Returns
    -------
    dict
        ``frames, fps, width, height, K, ref_frame, H_ground_ref, static_camera, name`` and, when
        present, ``groundtruth`` and ``camera_estimate`` (f_px, horizon_v, camera_height_m, stature_m,
        assumed, given, message).
    """
    import cv2  # lazy: reading a cached scene never needs OpenCV
    spec = read_camera_yaml(path)
    vpath = Path(video) if video else spec.video
    if vpath is None:
        raise BundleError(f"{spec.path}: no video: name one with 'video:' or put video.mp4 / frames/ "
                          f"beside camera.yaml")
    frames, vfps = read_video(vpath, start, stop, step)
    _check_ref_frame(spec, vpath, start, len(frames), step)
    H0, W0 = frames.shape[1:3]
    if (spec.width is not None and spec.width != W0) or (spec.height is not None and spec.height != H0):
        raise BundleError(f"{spec.path}: width/height {spec.width}x{spec.height} disagree with the "
                          f"video's {W0}x{H0}")
    fps = spec.fps if spec.fps is not None else vfps
    if fps is None:
        raise BundleError(f"{spec.path}: fps is required for a frames folder (the container has none)")
    K = _resolve_K(spec, W0, H0)
    sel_stop = stop
    T = len(frames)
    index = start + step * np.arange(T)          # original frame numbers
    if spec.distortion is not None:
        newK = K.copy()
        frames = np.stack([cv2.undistort(f, K, spec.distortion, None, newK) for f in frames])
    # reference homography: from the extrinsics when given (exact), else from the ground points
    src_ref = spec.ref_frame
    ip = spec.image_points
    if ip is not None and spec.distortion is not None:
        ip = cv2.undistortPoints(ip.reshape(-1, 1, 2), K, spec.distortion, P=K).reshape(-1, 2)
    if spec.extrinsics_R is not None:
        if src_ref >= len(spec.extrinsics_R):
            raise BundleError(f"{spec.path}: ref_frame {src_ref} beyond the {len(spec.extrinsics_R)} extrinsics")
        Hg = normalize_homography(ground_homography(K, spec.extrinsics_R[src_ref], spec.extrinsics_t[src_ref]))
        if ip is not None:
            from ..camera import apply_homography
            err = np.abs(apply_homography(Hg, spec.ground_points) - ip).max()
            if not err < 1.0:
                raise BundleError(f"{spec.path}: the ground points disagree with the extrinsics of frame "
                                  f"{src_ref} by {err:.1f} px; fix one or drop the other")
    elif ip is not None:
        _check_points_inside(spec.image_points, W0, H0, str(spec.path))
        Hg = ground_homography_from_points(ip, spec.ground_points, where=str(spec.path))
    else:
        Hg = None
    static = spec.static_camera
    if static is None:
        static = True
        if spec.extrinsics_R is not None:
            static = bool(np.allclose(spec.extrinsics_R, spec.extrinsics_R[0]) and
                          np.allclose(spec.extrinsics_t, spec.extrinsics_t[0]))
    hit = np.nonzero(index == src_ref)[0]
    camera_estimate = None
    if Hg is None:      # no ground points: the partial camera, completed from the person if needed
        K, Hg, ref, static, camera_estimate = _camera_without_ground(spec, frames, K, spec.static_camera,
                                                                     camera_from_person)
    elif len(hit):
        ref = int(hit[0])
    elif spec.extrinsics_R is not None and index[0] < len(spec.extrinsics_R):
        ref = 0
        Hg = normalize_homography(ground_homography(K, spec.extrinsics_R[index[0]], spec.extrinsics_t[index[0]]))
    elif static:
        ref = 0
    else:
        raise BundleError(f"{spec.path}: the ground is given in frame {src_ref}, which the frame "
                          f"selection (start={start}, stop={sel_stop}, step={step}) leaves out; "
                          f"include it or mark new ground points")
    if scale != 1.0:
        if scale <= 0:
            raise BundleError(f"read_bundle: scale must be positive, got {scale}")
        S = _scale_matrix(scale)
        w, h = int(round(W0 * scale)), int(round(H0 * scale))
        interp = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
        frames = np.stack([cv2.resize(f, (w, h), interpolation=interp) for f in frames])
        K = S @ K
        Hg = normalize_homography(S @ Hg)
    out: dict[str, Any] = {
        "frames": np.ascontiguousarray(frames), "fps": float(fps / step),
        "width": int(frames.shape[2]), "height": int(frames.shape[1]), "K": K,
        "ref_frame": ref, "H_ground_ref": Hg, "static_camera": bool(static), "name": spec.name,
    }
    if camera_estimate is not None:
        out["camera_estimate"] = camera_estimate
    gpath = spec.path.parent / "groundtruth.h5"
    if groundtruth and gpath.is_file():
        gt = read_groundtruth(gpath)
        n_total = None
        for k in _PER_FRAME:
            if k in gt:
                n_total = len(gt[k]) if n_total is None else n_total
                if len(gt[k]) != n_total:
                    raise BundleError(f"{gpath}: '{k}' has {len(gt[k])} frames, others {n_total}")
        if n_total is not None and index[-1] >= n_total:
            raise BundleError(f"{gpath}: ground truth covers {n_total} frames, the video has more")
        for k in _PER_FRAME:
            if k in gt:
                gt[k] = gt[k][index]
        if "key_frames" in gt:
            kf = np.asarray(gt["key_frames"], int)
            rel = (kf - start) / step
            keep = (rel >= -0.5) & (rel < T - 0.5)      # to the nearest kept frame
            gt["key_frames"] = np.round(rel[keep]).astype(int)
            if "key_names" in gt:
                gt["key_names"] = np.asarray(gt["key_names"])[keep]
        if scale != 1.0:
            S = _scale_matrix(scale)
            w, h = out["width"], out["height"]
            if "K" in gt:
                gt["K"] = S @ gt["K"]
            if "H_ground" in gt:
                gt["H_ground"] = normalize_homography(S @ gt["H_ground"])
            if "background" in gt:
                gt["background"] = np.stack([cv2.resize(f, (w, h), interpolation=cv2.INTER_AREA)
                                             for f in gt["background"]])
            if "person_mask" in gt:
                gt["person_mask"] = np.stack([cv2.resize(m.astype(np.uint8), (w, h),
                                              interpolation=cv2.INTER_NEAREST) > 0
                                              for m in gt["person_mask"]])
            if "person_box" in gt:
                gt["person_box"] = gt["person_box"] * scale
        out["groundtruth"] = gt
    return out
