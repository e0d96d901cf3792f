"""Z-buffered, textured and shaded rendering of bodies made of rounded cones and spheroids.

This is the synthetic world's body renderer (``keypose_flow.render.parts`` is the fast label renderer
used by templates and the refiner). Every pixel inside a primitive's projected bounding box casts a ray
from the camera centre through the pixel centre; the ray is intersected exactly with the primitive and
the nearest hit over all primitives wins (exact self-occlusion, vectorised over all pixels of all
primitives at once, no Python loop over pixels or parts).

Primitives
----------
``ROUND_CONE`` (kind 0)
    A tapered cylinder with spherical ends: the union of all spheres whose centre runs linearly from
    end ``a`` (radius ``ra``) to end ``b`` (radius ``rb``). Needs ``|ra - rb| < |b - a|``.
``SPHEROID`` (kind 1)
    An ellipsoid of revolution whose long axis is the segment ``a``-``b`` (semi-axis ``|b - a| / 2``)
    and whose equatorial radius is ``ra``.

Each primitive carries a texture (``(th, tw, 3)`` uint8 BGR, same size for all primitives) indexed by
the angle around the axis (columns) and the position along it (rows), and is shaded with a Lambertian
directional light plus ambient light.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera

__all__ = ["ROUND_CONE", "SPHEROID", "Primitives", "BodyRender", "intersect", "render_primitives",
           "primitives_bbox"]

ROUND_CONE = 0
SPHEROID = 1
_N_CIRCLE = 16
_ANG = np.linspace(0.0, 2.0 * np.pi, _N_CIRCLE, endpoint=False)
_CIRCLE = np.stack([np.cos(_ANG), np.sin(_ANG)], axis=-1)


@dataclass
class Primitives:
    """A set of P primitives in world coordinates.

    Attributes
    ----------
    a, b : ndarray of shape (P, 3)
        End points, world metres.
    ra, rb : ndarray of shape (P,)
        Radii at ``a`` and ``b`` (spheroids use ``ra``), metres.
    kind : ndarray of shape (P,), int
        ``ROUND_CONE`` or ``SPHEROID``.
    label : ndarray of shape (P,), int
        Value written into the label map (e.g. part index + 1); must be >= 1.
    texture : ndarray of shape (P, th, tw, 3), uint8
        Per-primitive texture, BGR.
    ref : ndarray of shape (P, 3)
        A world direction not parallel to the axis; the texture's angle 0 lies towards it.
    """

    a: np.ndarray
    b: np.ndarray
    ra: np.ndarray
    rb: np.ndarray
    kind: np.ndarray
    label: np.ndarray
    texture: np.ndarray
    ref: np.ndarray

    def __len__(self) -> int:
        return len(self.a)

    @staticmethod
    def concatenate(items: list["Primitives"]) -> "Primitives":
        """Join several primitive sets (textures must have the same size)."""
        f = {k: np.concatenate([getattr(p, k) for p in items]) for k in
             ("a", "b", "ra", "rb", "kind", "label", "texture", "ref")}
        return Primitives(**f)


@dataclass
class BodyRender:
    """Result of :func:`render_primitives` over a box ``(u0, v0, u1, v1)`` of the image.

    Attributes
    ----------
    box : tuple of int
        ``(u0, v0, u1, v1)``, exclusive end; the arrays below cover ``[v0:v1, u0:u1]``.
    color : ndarray of shape (h, w, 3), uint8
        Shaded colour where ``label > 0`` (0 elsewhere), BGR.
    depth : ndarray of shape (h, w), float64
        Camera z of the visible surface, metres (``inf`` where nothing was hit).
    label : ndarray of shape (h, w), int32
        Label of the visible primitive (0 = nothing).
    """

    box: tuple[int, int, int, int]
    color: np.ndarray
    depth: np.ndarray
    label: np.ndarray


def intersect(origin: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, ra: np.ndarray,
              rb: np.ndarray, kind: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest intersection of rays with primitives (one primitive per ray).

    Parameters
    ----------
    origin : ndarray of shape (3,) or (N, 3)
        Ray origin, world metres.
    d : ndarray of shape (N, 3)
        Unit ray directions.
    a, b : ndarray of shape (N, 3)
        Primitive end points.
    ra, rb : ndarray of shape (N,)
        Radii, metres.
    kind : ndarray of shape (N,), int
        ``ROUND_CONE`` or ``SPHEROID``.

    Returns
    -------
    t : ndarray of shape (N,)
        Distance along the ray to the first hit in front of the origin, metres (``inf`` for a miss).
    normal : ndarray of shape (N, 3)
        Unit outward surface normal at the hit (undefined for misses).
    axial : ndarray of shape (N,)
        Position of the hit along the axis in [0, 1] (0 at ``a``).
    """
    o = np.broadcast_to(np.asarray(origin, float), d.shape)
    ba = b - a
    oa = o - a
    n = d.shape[0]
    t_out = np.full(n, np.inf)
    nrm = np.zeros((n, 3))
    axial = np.zeros(n)

    cone = kind == ROUND_CONE
    if cone.any():
        i = np.nonzero(cone)[0]
        _round_cone(o[i], d[i], a[i], b[i], ra[i], rb[i], ba[i], oa[i], i, t_out, nrm, axial)
    sph = ~cone
    if sph.any():
        i = np.nonzero(sph)[0]
        _spheroid(d[i], ba[i], oa[i], ra[i], i, t_out, nrm, axial)
    return t_out, nrm, axial


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", x, y)


def _round_cone(o, d, a, b, ra, rb, ba, oa, idx, t_out, nrm, axial):
    """Ray vs. rounded cone (I. Quilez's closed form); writes hits into the output arrays."""
    ob = o - b
    rr = ra - rb
    m0 = _dot(ba, ba)
    m1 = _dot(ba, oa)
    m2 = _dot(ba, d)
    m3 = _dot(d, oa)
    m5 = _dot(oa, oa)
    m6 = _dot(ob, d)
    m7 = _dot(ob, ob)
    d2 = m0 - rr * rr
    k2 = d2 - m2 * m2
    k1 = d2 * m3 - m1 * m2 + m2 * rr * ra
    k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra
    h = k1 * k1 - k0 * k2
    with np.errstate(invalid="ignore", divide="ignore"):
        t_body = (-np.sqrt(np.maximum(h, 0.0)) - k1) / k2
    y = m1 - ra * rr + t_body * m2
    body = (h >= 0.0) & (np.abs(k2) > 1e-12) & (y > 0.0) & (y < d2) & (t_body > 0.0)
    # caps (spheres at both ends)
    h1 = m3 * m3 - m5 + ra * ra
    h2 = m6 * m6 - m7 + rb * rb
    t1 = np.where(h1 > 0, -m3 - np.sqrt(np.maximum(h1, 0.0)), np.inf)
    t2 = np.where(h2 > 0, -m6 - np.sqrt(np.maximum(h2, 0.0)), np.inf)
    t1 = np.where(t1 > 0, t1, np.inf)
    t2 = np.where(t2 > 0, t2, np.inf)
    use2 = t2 < t1
    t_cap = np.where(use2, t2, t1)
    t = np.where(body, t_body, t_cap)
    hit = np.isfinite(t)
    p_oa = oa + t[:, None] * d                         # hit point relative to a
    n_body = d2[:, None] * p_oa - ba * y[:, None]
    n_cap = np.where(use2[:, None], p_oa - ba, p_oa)
    nv = np.where(body[:, None], n_body, n_cap)
    with np.errstate(invalid="ignore", divide="ignore"):
        nv = nv / np.linalg.norm(nv, axis=1, keepdims=True)
        ax = np.where(body, y / d2, np.where(use2, 1.0, 0.0))
    t_out[idx] = np.where(hit, t, np.inf)
    nrm[idx] = nv
    axial[idx] = np.clip(ax, 0.0, 1.0)


def _spheroid(d, ba, oa, ra, idx, t_out, nrm, axial):
    """Ray vs. spheroid with long axis a-b and equatorial radius ra."""
    L = np.linalg.norm(ba, axis=1)
    w = ba / L[:, None]
    half = 0.5 * L
    oc = oa - 0.5 * ba                                  # origin relative to the centre
    s = (ra / half - 1.0)[:, None]                      # squash the axis to make a sphere of radius ra
    oc2 = oc + s * _dot(oc, w)[:, None] * w
    d2v = d + s * _dot(d, w)[:, None] * w
    A = _dot(d2v, d2v)
    B = _dot(oc2, d2v)
    C = _dot(oc2, oc2) - ra * ra
    h = B * B - A * C
    t = (-B - np.sqrt(np.maximum(h, 0.0))) / A
    hit = (h >= 0) & (t > 0)
    p = oc + t[:, None] * d
    along = _dot(p, w)
    g = p + ((ra / half) ** 2 - 1.0)[:, None] * along[:, None] * w  # gradient of the implicit form
    with np.errstate(invalid="ignore", divide="ignore"):
        g = g / np.linalg.norm(g, axis=1, keepdims=True)
    t_out[idx] = np.where(hit, t, np.inf)
    nrm[idx] = g
    axial[idx] = np.clip(0.5 + along / L, 0.0, 1.0)


def _outline_points(prims: Primitives, camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Projected disc outlines at both ends of every primitive: (P, 2n, 2) pixels and (P,) in-front flag."""
    ends = np.stack([prims.a, prims.b], axis=1)                       # (P, 2, 3)
    uv, z = camera.project(ends)
    f = 0.5 * (camera.K[0, 0] + camera.K[1, 1])
    rad = np.stack([prims.ra, np.where(prims.kind == SPHEROID, prims.ra, prims.rb)], axis=1)
    # spheroids: the long axis end points already bound the shape along the axis
    rpx = 1.15 * f * rad / np.maximum(z, 1e-6) + 1.0
    pts = uv[:, :, None, :] + rpx[:, :, None, None] * _CIRCLE[None, None]
    front = (z > 0.05).all(axis=1)
    return pts.reshape(len(prims), -1, 2), front


def primitives_bbox(prims: Primitives, camera: Camera, margin: int = 1) -> tuple[int, int, int, int]:
    """Integer box ``(u0, v0, u1, v1)`` (exclusive end, clipped to the image) covering the primitives.

    Empty when ``u1 <= u0`` or ``v1 <= v0``.
    """
    pts, front = _outline_points(prims, camera)
    pts = pts[front].reshape(-1, 2)
    if len(pts) == 0:
        return 0, 0, 0, 0
    u0, v0 = np.floor(pts.min(axis=0)).astype(int) - margin
    u1, v1 = np.ceil(pts.max(axis=0)).astype(int) + margin + 1
    return max(u0, 0), max(v0, 0), min(u1, camera.width), min(v1, camera.height)


def _first_hits(C: np.ndarray, dirs: np.ndarray, part: np.ndarray, prims: Primitives
                ) -> np.ndarray:
    """Distance to the first hit of each ray with its primitive (``inf`` for a miss), metres.

    Per-primitive constants (everything that depends only on the camera centre and the primitive)
    are computed once; per ray only three dot products and scalar algebra remain.
    """
    a, b = prims.a, prims.b
    ra, rb = prims.ra, prims.rb
    ba = b - a
    oa = C - a
    ob = C - b
    rr = ra - rb
    m0 = np.sum(ba * ba, axis=1)
    m1 = np.sum(ba * oa, axis=1)
    m5 = np.sum(oa * oa, axis=1)
    m7 = np.sum(ob * ob, axis=1)
    d2 = m0 - rr * rr
    t = np.full(len(part), np.inf)
    cone = prims.kind[part] == ROUND_CONE
    if cone.all():
        ic = slice(None)
        pc = part
    else:
        ic = np.nonzero(cone)[0]
        pc = part[ic]
    if len(pc):
        d = dirs[ic]
        m2 = np.einsum("ij,ij->i", d, ba[pc])
        m3 = np.einsum("ij,ij->i", d, oa[pc])
        m6 = np.einsum("ij,ij->i", d, ob[pc])
        d2p, rrp, rap, m1p = d2[pc], rr[pc], ra[pc], m1[pc]
        k2 = d2p - m2 * m2
        k1 = d2p * m3 - m1p * m2 + m2 * rrp * rap
        k0 = (d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra)[pc]
        h = k1 * k1 - k0 * k2
        with np.errstate(invalid="ignore", divide="ignore"):
            tb = (-np.sqrt(np.maximum(h, 0.0)) - k1) / k2
        y = m1p - rap * rrp + tb * m2
        body = (h >= 0.0) & (np.abs(k2) > 1e-12) & (y > 0.0) & (y < d2p) & (tb > 0.0)
        h1 = m3 * m3 - m5[pc] + rap * rap
        h2 = m6 * m6 - m7[pc] + rb[pc] ** 2
        t1 = -m3 - np.sqrt(np.maximum(h1, 0.0))
        t2 = -m6 - np.sqrt(np.maximum(h2, 0.0))
        t1 = np.where((h1 > 0) & (t1 > 0), t1, np.inf)
        t2 = np.where((h2 > 0) & (t2 > 0), t2, np.inf)
        t[ic] = np.where(body, tb, np.minimum(t1, t2))
    if not cone.all():
        isph = np.nonzero(~cone)[0]
        ps = part[isph]
        ts, _, _ = intersect(C, dirs[isph], a[ps], b[ps], ra[ps], rb[ps], prims.kind[ps])
        t[isph] = ts
    return t


def render_primitives(prims: Primitives, camera: Camera, light_dir: np.ndarray = (0.3, -0.4, 0.85),
                      ambient: float = 0.45, diffuse: float = 0.65,
                      box: tuple[int, int, int, int] | None = None) -> BodyRender:
    """Render primitives with exact occlusion inside their bounding box.

    Rays are first intersected with their primitive for the distance only; after the z-buffer
    selection, normals and texture coordinates are computed for the visible pixels alone.

    Parameters
    ----------
    prims : Primitives
    camera : Camera
    light_dir : array_like of shape (3,)
        Direction towards the light, world (normalised here).
    ambient, diffuse : float
        Shading ``texture * (ambient + diffuse * max(0, n . l))``.
    box : (u0, v0, u1, v1), optional
        Region to render; defaults to :func:`primitives_bbox`.

    Returns
    -------
    BodyRender
    """
    pts, front = _outline_points(prims, camera)
    if box is None:
        fp = pts[front].reshape(-1, 2)
        if len(fp):
            bu0, bv0 = np.floor(fp.min(axis=0)).astype(int) - 1
            bu1, bv1 = np.ceil(fp.max(axis=0)).astype(int) + 2
            box = (max(bu0, 0), max(bv0, 0), min(bu1, camera.width), min(bv1, camera.height))
        else:
            box = (0, 0, 0, 0)
    u0, v0, u1, v1 = (int(x) for x in box)
    bw, bh = max(u1 - u0, 0), max(v1 - v0, 0)
    color = np.zeros((bh, bw, 3), np.uint8)
    depth = np.full((bh, bw), np.inf)
    label = np.zeros((bh, bw), np.int32)
    empty = BodyRender((u0, v0, u1, v1), color, depth, label)
    if bw == 0 or bh == 0 or len(prims) == 0:
        return empty

    lo = np.floor(np.nan_to_num(pts.min(axis=1), nan=0.0)).astype(int)
    hi = np.ceil(np.nan_to_num(pts.max(axis=1), nan=0.0)).astype(int) + 1
    lo = np.maximum(lo, [u0, v0])
    hi = np.minimum(hi, [u1, v1])
    wh = np.where(front[:, None], np.maximum(hi - lo, 0), 0)
    counts = wh[:, 0] * wh[:, 1]
    n = int(counts.sum())
    if n == 0:
        return empty
    part = np.repeat(np.arange(len(prims)), counts)
    start = np.cumsum(counts) - counts
    local = np.arange(n) - start[part]
    pw = wh[part, 0]
    u = lo[part, 0] + local % pw
    v = lo[part, 1] + local // pw

    M = camera.R.T @ np.linalg.inv(camera.K)              # pixel (u, v, 1) -> world direction
    dirs = u[:, None] * M[:, 0] + v[:, None] * M[:, 1] + M[:, 2]
    dirs /= np.sqrt(np.einsum("ij,ij->i", dirs, dirs))[:, None]
    C = camera.center
    t = _first_hits(C, dirs, part, prims)
    hit = np.nonzero(np.isfinite(t))[0]
    if len(hit) == 0:
        return empty
    pid = (v[hit] - v0) * bw + (u[hit] - u0)
    order = np.lexsort((t[hit], pid))
    ps = pid[order]
    first = np.ones(len(order), bool)
    first[1:] = ps[1:] != ps[:-1]
    sel = hit[order[first]]
    part, u, v, t, dirs = part[sel], u[sel], v[sel], t[sel], dirs[sel]

    # surface at the visible hits: normal and texture coordinates
    pa, pb = prims.a[part], prims.b[part]
    ra, rb = prims.ra[part], prims.rb[part]
    ba = pb - pa
    hitp = C + t[:, None] * dirs
    rel = hitp - pa
    L2 = np.einsum("ij,ij->i", ba, ba)
    L = np.sqrt(L2)
    w = ba / L[:, None]
    along = np.einsum("ij,ij->i", rel, w)
    cone = prims.kind[part] == ROUND_CONE
    # round cone: the sphere centre along the axis whose surface holds the hit point
    # (I. Quilez's normal d2 (p - a) - (b - a) y, written as the sphere centre's axial position)
    rr = ra - rb
    s_c = np.clip(L * (along * L - ra * rr) / np.maximum(L2 - rr * rr, 1e-12), 0.0, L)
    n_cone = rel - s_c[:, None] * w
    # spheroid: gradient of the implicit surface
    half = 0.5 * L
    q = rel - 0.5 * ba
    qa = along - half
    n_sph = q + ((ra / half) ** 2 - 1.0)[:, None] * qa[:, None] * w
    nrm = np.where(cone[:, None], n_cone, n_sph)
    nrm /= np.maximum(np.sqrt(np.einsum("ij,ij->i", nrm, nrm)), 1e-12)[:, None]
    ax = np.clip(np.where(cone, s_c / L, along / L), 0.0, 1.0)

    ref = prims.ref[part]
    e1 = ref - np.einsum("ij,ij->i", ref, w)[:, None] * w
    e1 /= np.sqrt(np.einsum("ij,ij->i", e1, e1))[:, None] + 1e-12
    e2 = np.cross(w, e1)
    ang = np.arctan2(np.einsum("ij,ij->i", rel, e2), np.einsum("ij,ij->i", rel, e1))
    th, tw = prims.texture.shape[1:3]
    col = ((ang * (0.5 / np.pi)) % 1.0 * tw).astype(int) % tw
    row = np.minimum((ax * th).astype(int), th - 1)
    tex = prims.texture[part, row, col].astype(np.float32)
    ld = np.asarray(light_dir, float)
    ld = ld / np.linalg.norm(ld)
    lam = np.maximum(nrm @ ld, 0.0)
    facing = np.clip(-np.einsum("ij,ij->i", nrm, dirs), 0.0, 1.0)
    shade = (ambient + diffuse * lam) * (0.75 + 0.25 * facing)
    rgb = np.clip(tex * shade[:, None].astype(np.float32), 0, 255).astype(np.uint8)

    zc = t * (dirs @ camera.R[2])                         # camera z of the hit
    ly, lx = v - v0, u - u0
    color[ly, lx] = rgb
    depth[ly, lx] = zc
    label[ly, lx] = prims.label[part]
    return BodyRender((u0, v0, u1, v1), color, depth, label)
