"""The z-buffered renderer: exact ray-primitive hits, occlusion order, shading inside the box."""
import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.render.zbuffer import ROUND_CONE, SPHEROID, Primitives, intersect, render_primitives


def _sd_round_cone(p, a, b, r1, r2):
    """Signed distance to a rounded cone (I. Quilez), for checking hits."""
    ba = b - a
    l2 = ba @ ba
    rr = r1 - r2
    a2 = l2 - rr * rr
    il2 = 1.0 / l2
    pa = p - a
    y = pa @ ba
    z = y - l2
    x2 = np.sum((pa * l2 - ba * y) ** 2)
    y2, z2 = y * y * l2, z * z * l2
    k = np.sign(rr) * rr * rr * x2
    if np.sign(z) * a2 * z2 > k:
        return np.sqrt(x2 + z2) * il2 - r2
    if np.sign(y) * a2 * y2 < k:
        return np.sqrt(x2 + y2) * il2 - r1
    return (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - r1


def _rays(rng, n):
    a = rng.normal(size=(n, 3)) * 0.3
    b = a + rng.normal(size=(n, 3)) * 0.4
    ra = rng.uniform(0.05, 0.2, n)
    rb = rng.uniform(0.05, 0.2, n)
    o = np.array([0.0, 0.0, -5.0])
    d = (a + b) / 2 + rng.normal(size=(n, 3)) * 0.15 - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ok = np.abs(ra - rb) < 0.9 * np.linalg.norm(b - a, axis=1)
    return o, d[ok], a[ok], b[ok], ra[ok], rb[ok]


def test_round_cone_hits_lie_on_the_surface_and_are_first():
    rng = np.random.default_rng(0)
    o, d, a, b, ra, rb = _rays(rng, 300)
    t, n, ax = intersect(o, d, a, b, ra, rb, np.full(len(d), ROUND_CONE))
    hits = np.isfinite(t)
    assert hits.sum() > 50
    for i in np.nonzero(hits)[0][:80]:
        assert abs(_sd_round_cone(o + t[i] * d[i], a[i], b[i], ra[i], rb[i])) < 1e-9
        # a point slightly before the hit is outside
        assert _sd_round_cone(o + (t[i] - 1e-3) * d[i], a[i], b[i], ra[i], rb[i]) > 0
    for i in np.nonzero(~hits)[0][:80]:
        ts = np.linspace(0, 10, 2001)
        assert min(_sd_round_cone(o + s * d[i], a[i], b[i], ra[i], rb[i]) for s in ts) > -1e-3


def test_spheroid_hits_satisfy_the_implicit_equation():
    rng = np.random.default_rng(1)
    o, d, a, b, ra, rb = _rays(rng, 300)
    t, n, ax = intersect(o, d, a, b, ra, rb, np.full(len(d), SPHEROID))
    ok = np.isfinite(t)
    assert ok.sum() > 50
    L = np.linalg.norm(b - a, axis=1)
    p = o + t[ok, None] * d[ok] - (a[ok] + b[ok]) / 2
    w = (b[ok] - a[ok]) / L[ok, None]
    al = np.sum(p * w, axis=1)
    perp = p - al[:, None] * w
    F = np.sum(perp ** 2, axis=1) / ra[ok] ** 2 + al ** 2 / (L[ok] / 2) ** 2
    np.testing.assert_allclose(F, 1.0, atol=1e-9)


def _prims(a, b, r, labels, kind=ROUND_CONE):
    P = len(a)
    tex = np.full((P, 8, 8, 3), 200, np.uint8)
    return Primitives(np.asarray(a, float), np.asarray(b, float), np.full(P, r), np.full(P, r),
                      np.full(P, kind), np.asarray(labels), tex, np.tile([1.0, 0, 0], (P, 1)))


@pytest.fixture()
def camera():
    R, t = look_at([0, -5, 1.0], [0, 0, 1.0])
    return Camera(intrinsics(300, 160, 120), R, t, 160, 120)


def test_nearer_primitive_occludes_farther_one(camera):
    # two vertical cylinders on the same line of sight, the one at y = -1 is nearer the camera
    prims = _prims([[0, 1.0, 0.5], [0, -1.0, 0.5]], [[0, 1.0, 1.5], [0, -1.0, 1.5]], 0.15, [1, 2])
    r = render_primitives(prims, camera)
    u0, v0 = r.box[:2]
    uv, _ = camera.project(np.array([0.0, -1.0, 1.0]))
    c = (int(round(uv[1])) - v0, int(round(uv[0])) - u0)
    assert r.label[c] == 2
    # depth of the centre pixel: the near cylinder's front surface, camera z = 4 - 0.15
    assert abs(r.depth[c] - (4.0 - 0.15)) < 0.01
    # the far one is completely hidden behind the (wider-looking) near one
    assert (r.label == 1).sum() == 0
    # swapping the order of the primitives changes nothing
    prims2 = _prims([[0, -1.0, 0.5], [0, 1.0, 0.5]], [[0, -1.0, 1.5], [0, 1.0, 1.5]], 0.15, [2, 1])
    np.testing.assert_array_equal(render_primitives(prims2, camera).label, r.label)


def test_silhouette_width_matches_projection(camera):
    prims = _prims([[0, 0, 0.5]], [[0, 0, 1.5]], 0.2, [1])
    r = render_primitives(prims, camera)
    row = r.label[r.label.shape[0] // 2]
    width = (row > 0).sum()
    # a cylinder of radius 0.2 m at 5 m seen with f = 300 px: 2 * 300 * 0.2 / sqrt(25 - 0.04) px wide
    expected = 2 * 300 * 0.2 / np.sqrt(25 - 0.04)
    assert abs(width - expected) <= 1.5
    # lit side brighter than the ambient level, colours within the texture's range
    assert r.color[r.label > 0].max() <= 255 and r.color[r.label > 0].min() > 0
