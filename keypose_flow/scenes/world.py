"""The static synthetic world: textured ground, sky and skyline, boxes and walls, distractor bodies,
and the lighting drift; rendered per camera into colour and depth.

Rendering cost is kept low so that a whole frame takes a few milliseconds at 320 x 240:

- the ground is a ``cv2.warpPerspective`` of a coarse, wide texture and one of the fine texture over it
  (``BORDER_TRANSPARENT``) through the ground homography, masked to the pixels whose ray points down,
  with distance haze;
- every box face is a textured rectangle: its pixels come from one ``cv2.remap`` inside the face's
  projected bounding box, with depth ``1 / q_3`` from the inverse face homography (exact plane depth);
- distractor bodies use :func:`keypose_flow.render.zbuffer.render_primitives` in their bounding box.

For a static camera the world is rendered once.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import Camera
from ..render.zbuffer import Primitives, render_primitives
from . import textures
from .signals import smooth_noise

__all__ = ["Face", "World", "box_faces", "build_world", "render_world", "lighting_drift",
           "place_clutter", "apply_gain"]


@dataclass
class Face:
    """A textured rectangle ``P0 + s E1 + r E2``, s, r in [0, 1].

    Attributes
    ----------
    p0, e1, e2 : ndarray of shape (3,)
        Corner and edge vectors, world metres (texture columns follow e1, rows e2).
    normal : ndarray of shape (3,)
        Outward unit normal (faces seen from behind are culled).
    texture : ndarray of shape (th, tw, 3), uint8 BGR
    """

    p0: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    normal: np.ndarray
    texture: np.ndarray


@dataclass
class World:
    """Everything static in a synthetic scene.

    Attributes
    ----------
    ground_tex : ndarray of shape (Ht, Wt, 3), uint8
        Ground texture; pixel (c, r) is at ground ``origin + (c, r) * res``.
    origin : ndarray of shape (2,)
        Ground coordinates of texture pixel (0, 0), metres.
    res : float
        Metres per texture pixel.
    far_tex, far_origin, far_res : ndarray, ndarray, float
        A coarse ground texture over a much larger extent, shown where the fine one ends.
    faces : list of Face
    distractors : Primitives or None
        Static bodies standing in the scene.
    sky_top, sky_horizon, haze : ndarray of shape (3,)
        Colours (BGR float).
    fog : float
        Haze distance, metres (ground colour is mixed with ``haze`` by ``1 - exp(-d / fog)``).
    skyline, skyline_top : ndarray
        Panorama texture (h, w, 3) over azimuth and its top profile (w,) as fractions of
        ``skyline_elev`` radians above the horizon.
    skyline_elev : float
        Elevation of the panorama's top row, radians.
    light_dir : ndarray of shape (3,)
        Direction towards the sun.
    """

    ground_tex: np.ndarray
    origin: np.ndarray
    res: float
    faces: list = field(default_factory=list)
    distractors: Primitives | None = None
    sky_top: np.ndarray = field(default_factory=lambda: np.array([200.0, 150.0, 90.0]))
    sky_horizon: np.ndarray = field(default_factory=lambda: np.array([235.0, 220.0, 205.0]))
    haze: np.ndarray = field(default_factory=lambda: np.array([200.0, 200.0, 195.0]))
    fog: float = 90.0
    skyline: np.ndarray | None = None
    skyline_top: np.ndarray | None = None
    skyline_elev: float = 0.12
    light_dir: np.ndarray = field(default_factory=lambda: np.array([0.4, -0.3, 0.85]))
    far_tex: np.ndarray | None = None
    far_origin: np.ndarray | None = None
    far_res: float = 0.2


def box_faces(center_xy: np.ndarray, size: np.ndarray, yaw: float, style: str,
              rng: np.random.Generator, px_per_m: float = 60.0) -> list[Face]:
    """The four sides and the top of a box standing on the ground.

    Parameters
    ----------
    center_xy : array_like of shape (2,)
        Centre of the footprint, metres.
    size : array_like of shape (3,)
        Extent along its own x, y and the height, metres.
    yaw : float
        Rotation about z, radians.
    style : str
        One of ``textures.WALL_STYLES``.
    rng : numpy.random.Generator
    px_per_m : float
        Texture resolution.
    """
    if style not in textures.WALL_STYLES:
        raise ValueError(f"box_faces: unknown style {style!r}; choose from {textures.WALL_STYLES}")
    make = getattr(textures, style)
    c, s = np.cos(yaw), np.sin(yaw)
    ax = np.array([c, s, 0.0])
    ay = np.array([-s, c, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    sx, sy, sz = (float(v) for v in size)
    ctr = np.array([center_xy[0], center_xy[1], 0.0])
    faces = []
    # side faces: (outward normal, half extent along normal, edge direction, edge length)
    for n, half, e, L in ((ax, sx / 2, ay, sy), (-ax, sx / 2, -ay, sy),
                          (ay, sy / 2, -ax, sx), (-ay, sy / 2, ax, sx)):
        top_left = ctr + n * half - e * (L / 2) + up * sz
        tw, th = max(8, int(L * px_per_m)), max(8, int(sz * px_per_m))
        faces.append(Face(top_left, e * L, -up * sz, n, make(th, tw, rng, px_per_m)))
    p0 = ctr - ax * sx / 2 - ay * sy / 2 + up * sz
    tw, th = max(8, int(sx * px_per_m)), max(8, int(sy * px_per_m))
    top = textures.plaster(th, tw, rng, px_per_m)
    faces.append(Face(p0, ax * sx, ay * sy, up, top))
    return faces


def place_clutter(rng: np.random.Generator, keep_clear: np.ndarray, sight_from: np.ndarray,
                  sight_to: np.ndarray, n: int, radius: tuple[float, float], centre: np.ndarray,
                  clearance: float = 1.6, min_sep: float = 1.5, sizes: np.ndarray | None = None,
                  max_tries: int = 4000) -> np.ndarray:
    """Ground positions for n objects that neither stand on the person's path nor between the camera
    and the person.

    Parameters
    ----------
    rng : numpy.random.Generator
    keep_clear : ndarray of shape (M, 2)
        Points of the person's path (metres); objects stay ``clearance`` away from them.
    sight_from, sight_to : ndarray of shape (S, 2)
        Camera centre and person position on the ground at sampled frames: objects keep
        ``clearance`` away from these sight lines.
    n : int
    radius : (r_min, r_max)
        Objects are drawn in this annulus around ``centre``, metres.
    centre : ndarray of shape (2,)
    clearance, min_sep : float
        Metres. ``sizes (n,)`` adds a per-object footprint radius to both.

    Returns
    -------
    ndarray of shape (k, 2), k <= n
        Accepted positions (fewer than n when the space is crowded).
    """
    sizes = np.zeros(n) if sizes is None else np.asarray(sizes, float)
    out: list[np.ndarray] = []
    a = sight_from[:, None, :]
    ab = (sight_to - sight_from)[:, None, :]
    tries = 0
    while len(out) < n and tries < max_tries:
        tries += 1
        k = len(out)
        r = np.sqrt(rng.uniform(radius[0] ** 2, radius[1] ** 2))
        th = rng.uniform(0, 2 * np.pi)
        p = centre + r * np.array([np.cos(th), np.sin(th)])
        need = clearance + sizes[k]
        if len(keep_clear) and np.min(np.linalg.norm(keep_clear - p, axis=1)) < need:
            continue
        if len(sight_from):
            w = np.clip(np.sum((p - a) * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-9), 0, 1)
            d = np.linalg.norm(a + w[..., None] * ab - p, axis=-1)
            if d.min() < need:
                continue
        if out and np.min(np.linalg.norm(np.array(out) - p, axis=1)) < min_sep + sizes[k]:
            continue
        out.append(p)
    return np.array(out).reshape(-1, 2)


def build_world(rng: np.random.Generator, extent: tuple[float, float, float, float],
                res: float = 0.02, max_tex: int = 4096) -> World:
    """A world with a paved ground over ``extent = (xmin, xmax, ymin, ymax)`` metres, a sky and a
    skyline; add faces and distractors afterwards.

    ``res`` (m / px) is raised if the texture would exceed ``max_tex`` pixels on a side.
    """
    xmin, xmax, ymin, ymax = extent
    res = max(res, (xmax - xmin) / max_tex, (ymax - ymin) / max_tex)
    w = int(np.ceil((xmax - xmin) / res))
    h = int(np.ceil((ymax - ymin) / res))
    tex = textures.paving(h, w, res, rng)
    sky, top = textures.skyline_panorama(48, 1440, rng)
    sun_az = rng.uniform(0, 2 * np.pi)
    sun_el = rng.uniform(0.6, 1.1)
    light = np.array([np.cos(sun_az) * np.cos(sun_el), np.sin(sun_az) * np.cos(sun_el), np.sin(sun_el)])
    far_res = 0.2
    far_half = 120.0
    cx, cy = 0.5 * (xmin + xmax), 0.5 * (ymin + ymax)
    n_far = int(2 * far_half / far_res)
    far = textures.paving(n_far, n_far, far_res, rng)
    far = cv2.GaussianBlur(far, (0, 0), 1.0)
    return World(tex, np.array([xmin, ymin], float), float(res), light_dir=light,
                 skyline=sky, skyline_top=top, far_tex=far,
                 far_origin=np.array([cx - far_half, cy - far_half]), far_res=far_res)


def _ray_planes(camera: Camera) -> np.ndarray:
    """``M = R^T K^-1``: world direction (camera z = 1) of pixel (u, v) is ``M @ (u, v, 1)``."""
    return camera.R.T @ np.linalg.inv(camera.K)


def _sky(world: World, M: np.ndarray, H: int, W: int, step: int = 4) -> np.ndarray:
    """Sky gradient and skyline at 1/step resolution, resized to (H, W, 3) uint8."""
    h, w = (H + step - 1) // step, (W + step - 1) // step
    u = (np.arange(w, dtype=np.float32) * step + 0.5 * (step - 1))
    v = (np.arange(h, dtype=np.float32) * step + 0.5 * (step - 1))
    M = M.astype(np.float32)
    dx = M[0, 0] * u[None, :] + M[0, 1] * v[:, None] + M[0, 2]
    dy = M[1, 0] * u[None, :] + M[1, 1] * v[:, None] + M[1, 2]
    dz = M[2, 0] * u[None, :] + M[2, 1] * v[:, None] + M[2, 2]
    elev = np.arctan2(dz, np.sqrt(dx * dx + dy * dy))
    t = np.clip(elev / 0.6, 0, 1)[..., None]
    col = world.sky_horizon.astype(np.float32) * (1 - t) + world.sky_top.astype(np.float32) * t
    if world.skyline is not None:
        low = elev < world.skyline_elev
        if low.any():
            sh, sw = world.skyline.shape[:2]
            az = np.arctan2(dy[low], dx[low])
            c = ((az * (0.5 / np.pi)) % 1.0 * sw).astype(np.int32) % sw
            frac = np.maximum(elev[low], 0) / world.skyline_elev
            top = world.skyline_top[c]
            inside = frac < top
            row = np.clip(((1 - frac / np.maximum(top, 1e-3)) * (sh - 1)).astype(int), 0, sh - 1)
            pix = 0.45 * world.skyline[row, c].astype(np.float32) + 0.55 * world.haze.astype(np.float32)
            cur = col[low]
            cur[inside] = pix[inside]
            col[low] = cur
    col = np.clip(col + 0.5, 0, 255).astype(np.uint8)
    return cv2.resize(col, (W, H), interpolation=cv2.INTER_LINEAR)[:H, :W]


def _haze_image(world: World, H: int, W: int) -> np.ndarray:
    """A constant (H, W, 3) uint8 image of the haze colour (cached on the world)."""
    cache = world.__dict__.setdefault("_haze_cache", {})
    if (H, W) not in cache:
        img = np.empty((H, W, 3), np.uint8)
        img[:] = np.clip(world.haze, 0, 255).astype(np.uint8)
        cache[(H, W)] = img
    return cache[(H, W)]


def render_world(world: World, camera: Camera, with_distractors: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render the static world.

    Returns
    -------
    color : ndarray of shape (H, W, 3), uint8 BGR
    depth : ndarray of shape (H, W), float32
        Camera z in metres (``inf`` for the sky).
    ground : ndarray of shape (H, W), bool
        Pixels that show the ground (not covered by a box or a distractor).
    """
    H, W = camera.height, camera.width
    M = _ray_planes(camera)
    C = camera.center
    u = np.arange(W, dtype=np.float32)
    v = np.arange(H, dtype=np.float32)
    dz = np.float32(M[2, 0]) * u[None, :] + np.float32(M[2, 1]) * v[:, None] + np.float32(M[2, 2])
    down = dz < -1e-6
    depth = np.full((H, W), np.inf, np.float32)
    np.divide(np.float32(-C[2]), dz, out=depth, where=down)

    color = _sky(world, M, H, W)
    # ground: one perspective warp of the texture, hazed with distance
    # (the coarse far texture first, then the fine one over it where it exists: BORDER_TRANSPARENT)
    Hc = camera.ground_homography()
    S = np.array([[world.res, 0, world.origin[0]], [0, world.res, world.origin[1]], [0, 0, 1.0]])
    if world.far_tex is not None:
        Sf = np.array([[world.far_res, 0, world.far_origin[0]], [0, world.far_res, world.far_origin[1]],
                       [0, 0, 1.0]])
        g = cv2.warpPerspective(world.far_tex, Hc @ Sf, (W, H), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
        cv2.warpPerspective(world.ground_tex, Hc @ S, (W, H), dst=g, flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_TRANSPARENT)
    else:
        g = cv2.warpPerspective(world.ground_tex, Hc @ S, (W, H), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REFLECT)
    near_w = np.exp(-np.minimum(depth, 1e4) * np.float32(1.0 / world.fog))
    g = cv2.blendLinear(g, _haze_image(world, H, W), near_w, 1.0 - near_w)
    cv2.copyTo(g, down.view(np.uint8), color)

    ground = down.copy()
    for i in _visible_faces(world, camera):
        _draw_face(world.faces[i], camera, color, depth, ground, world.light_dir)
    if with_distractors and world.distractors is not None and len(world.distractors):
        r = render_primitives(world.distractors, camera, light_dir=world.light_dir)
        u0, v0, u1, v1 = r.box
        if u1 > u0 and v1 > v0:
            dz_ = depth[v0:v1, u0:u1]
            m = r.label > 0
            m &= r.depth < dz_
            color[v0:v1, u0:u1][m] = r.color[m]
            dz_[m] = r.depth[m]
            ground[v0:v1, u0:u1][m] = False
    return color, depth, ground


def _visible_faces(world: World, camera: Camera) -> np.ndarray:
    """Indices of faces that face the camera and whose corners are not all outside one image side."""
    if not world.faces:
        return np.zeros(0, int)
    key = len(world.faces)
    packed = getattr(world, "_packed", None)
    if packed is None or packed[0] != key:
        corners = np.array([[f.p0, f.p0 + f.e1, f.p0 + f.e1 + f.e2, f.p0 + f.e2] for f in world.faces])
        normals = np.array([f.normal for f in world.faces])
        packed = (key, corners, normals)
        world._packed = packed  # type: ignore[attr-defined]
    _, corners, normals = packed
    C = camera.center
    front = np.einsum("fj,fj->f", normals, C - corners.mean(axis=1)) > 0
    uv, z = camera.project(corners)
    H, W = camera.height, camera.width
    ok = z > 0.05
    # a face is out of view if all its (in-front) corners are beyond one image border
    outside = ((ok & (uv[..., 0] < 0)).all(1) | (ok & (uv[..., 0] >= W)).all(1) |
               (ok & (uv[..., 1] < 0)).all(1) | (ok & (uv[..., 1] >= H)).all(1))
    outside &= ok.all(1)
    return np.nonzero(front & ~outside & ok.any(1))[0]


def _draw_face(f: Face, camera: Camera, color: np.ndarray, depth: np.ndarray, ground: np.ndarray,
               light: np.ndarray) -> None:
    C = camera.center
    ctr = f.p0 + 0.5 * (f.e1 + f.e2)
    if np.dot(f.normal, C - ctr) <= 0:
        return  # back face
    corners = np.array([f.p0, f.p0 + f.e1, f.p0 + f.e1 + f.e2, f.p0 + f.e2])
    uv, z = camera.project(corners)
    H, W = depth.shape
    if (z <= 0.05).all():
        return
    if (z > 0.05).all():
        u0, v0 = np.floor(uv.min(axis=0)).astype(int)
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 1
        u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, W), min(v1, H)
    else:
        u0, v0, u1, v1 = 0, 0, W, H
    if u1 <= u0 or v1 <= v0:
        return
    Hf = camera.K @ np.column_stack([camera.R @ f.e1, camera.R @ f.e2, camera.R @ f.p0 + camera.t])
    try:
        Hi = np.linalg.inv(Hf)
    except np.linalg.LinAlgError:
        return
    uu = np.arange(u0, u1, dtype=np.float32)
    vv = np.arange(v0, v1, dtype=np.float32)
    Hi = Hi.astype(np.float32)
    q2 = Hi[2, 0] * uu[None, :] + Hi[2, 1] * vv[:, None] + Hi[2, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        zf = 1.0 / q2
        s = (Hi[0, 0] * uu[None, :] + Hi[0, 1] * vv[:, None] + Hi[0, 2]) * zf
        r = (Hi[1, 0] * uu[None, :] + Hi[1, 1] * vv[:, None] + Hi[1, 2]) * zf
    dreg = depth[v0:v1, u0:u1]
    m = (zf > 0.05) & (s >= 0) & (s <= 1) & (r >= 0) & (r <= 1) & (zf < dreg)
    if not m.any():
        return
    th, tw = f.texture.shape[:2]
    pix = cv2.remap(f.texture, s * np.float32(tw) - 0.5, r * np.float32(th) - 0.5, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REFLECT)
    shade = 0.55 + 0.5 * max(0.0, float(np.dot(f.normal, light)))
    pix = cv2.convertScaleAbs(pix, alpha=shade)
    mu8 = m.view(np.uint8)
    creg = color[v0:v1, u0:u1]
    cv2.copyTo(pix, mu8, creg)
    cv2.copyTo(zf, mu8, dreg)
    greg = ground[v0:v1, u0:u1]
    np.logical_and(greg, ~m, out=greg)


def lighting_drift(n: int, strength: float, rng: np.random.Generator, correlation: float = 25.0
                   ) -> np.ndarray:
    """Per-frame colour gains (n, 3) BGR: slow brightness and colour-temperature drift.

    ``strength`` 1 gives about +-12 % brightness and +-4 % colour shift (one standard deviation).
    """
    if strength <= 0:
        return np.ones((n, 3))
    w = smooth_noise(n, 2, correlation, rng)
    bright = 1.0 + 0.12 * strength * w[:, 0]
    temp = 0.04 * strength * w[:, 1]
    return np.stack([bright * (1 - temp), bright, bright * (1 + temp)], axis=1)


def apply_gain(img: np.ndarray, gain: np.ndarray) -> np.ndarray:
    """Multiply BGR channels by ``gain (3,)`` with saturation, uint8 in and out."""
    m = np.diag(np.asarray(gain, np.float32))
    return cv2.transform(img, m)
