"""Motion model + forward kinematics for many frames at once (the refiner's population evaluations).

:meth:`MotionModel.joints <keypose_flow.motion_model.MotionModel.joints>` goes quaternion -> rotation
vector -> matrix for every bone and then walks the skeleton bone by bone (31 Python steps of batched
3 x 3 products). :func:`model_joints_many` computes the same joints (equal to ~1e-12 m) with the
quaternions turned into matrices directly, the root's heading applied as one product, and the skeleton
walked level by level: every bone of a tree depth at once (the CMU skeleton has 31 bones on 11 levels),
two ``np.matmul`` per level. Frames of any number of parameter vectors (a particle
layer, a simplex) go through one call, which is what makes a population's evaluation cheap.
"""
from __future__ import annotations

import weakref
from functools import lru_cache

import numpy as np

from ..mocap.rotations import quat_multiply, rot_z, rotvec_to_quat

__all__ = ["model_joints_many", "skeleton_levels", "forward_kinematics_levels", "mean_quats_at"]


@lru_cache(maxsize=32)
def _all_levels(parents: tuple[int, ...]):
    """Every bone at tree depth 1, 2, ... and its parent: ``((bones, parents), ...)``."""
    par = np.asarray(parents)
    depth = np.zeros(len(par), int)
    for b in range(1, len(par)):
        depth[b] = depth[par[b]] + 1
    return tuple((np.flatnonzero(depth == d), par[depth == d]) for d in range(1, int(depth.max()) + 1))


@lru_cache(maxsize=32)
def _paths(parents: tuple[int, ...]):
    """The root-to-leaf paths of the tree for a running sum along them: ``(index (L, D + 1), pos (B,))``.

    ``index[l]`` lists path l's bones from the root (0) on, padded with ``B`` (a zero column appended to
    the summed array); ``pos[b]`` is a flat position of bone b in ``index`` (on any path through b: every
    path through b has the same prefix up to b, so a sequential running sum gives it the same value)."""
    par = np.asarray(parents)
    B = len(par)
    has_child = np.zeros(B, bool)
    has_child[par[1:]] = True
    paths = []
    for leaf in np.flatnonzero(~has_child):
        chain = [int(leaf)]
        while chain[-1] != 0:
            chain.append(int(par[chain[-1]]))
        paths.append(chain[::-1])
    D = max(len(p) for p in paths)
    index = np.full((len(paths), D), B, np.intp)
    pos = np.full(B, -1, np.intp)
    for i, p in enumerate(paths):
        index[i, :len(p)] = p
        for k, b in enumerate(p):
            if pos[b] < 0:
                pos[b] = i * D + k
    return index, pos


@lru_cache(maxsize=32)
def _levels(parents: tuple[int, ...]):
    B = len(parents)
    par = np.asarray(parents)
    depth = np.zeros(B, int)
    for b in range(1, B):
        depth[b] = depth[par[b]] + 1
    inner = np.zeros(B, bool)
    inner[par[1:]] = True                       # bones with children (their world rotation is needed)
    levels = tuple((np.flatnonzero((depth == d) & inner), par[(depth == d) & inner])
                   for d in range(1, int(depth.max()) + 1) if np.any((depth == d) & inner))
    chain = np.zeros((B, B))                    # chain[b, c] = 1: c is b or an ancestor of b (c >= 1)
    for b in range(1, B):
        c = b
        while c > 0:
            chain[b, c] = 1.0
            c = par[c]
    return levels, chain


def skeleton_levels(skeleton) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """The bones with children at every tree depth 1, 2, ... and their parents: ``((bones, parents), ...)``."""
    return _levels(tuple(int(p) for p in skeleton.parents))[0]


def forward_kinematics_levels(skeleton, root_pos: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Joint positions from local rotation *matrices*, one tree level at a time.

    World rotations are composed level by level for the bones that have children only; every bone's
    world offset is then its parent's world rotation applied to its locally rotated offset (one batched
    product), and the joints are the root plus the sums of the offsets along each chain (one product
    with the skeleton's 0/1 chain matrix).

    Parameters
    ----------
    skeleton : Skeleton
        B bones (``parents``, ``offsets`` metres).
    root_pos : ndarray of shape (R, 3)
        Root positions, metres.
    local : ndarray of shape (R, B, 3, 3)
        Local rotation matrices (the root's in world axes).

    Returns
    -------
    ndarray of shape (R, B, 3)
        Bone end positions, metres (as :func:`keypose_flow.mocap.kinematics.forward_kinematics`, to
        float rounding).
    """
    levels, chain = _levels(tuple(int(p) for p in skeleton.parents))
    par = np.asarray(skeleton.parents)
    off = np.asarray(skeleton.offsets, float)
    W = local.copy()                                                   # world rotations (inner bones)
    for bones, parents in levels:
        W[:, bones] = np.matmul(W[:, parents], local[:, bones])
    lo = np.matmul(local[:, 1:], off[1:, :, None])                    # (R, B - 1, 3, 1)
    wo = np.matmul(W[:, par[1:]], lo)[..., 0]                          # world offsets of bones 1..B-1
    return np.asarray(root_pos, float)[:, None, :] + np.matmul(chain[:, 1:], wo)


_SLERP_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _slerp_table(model):
    """Per phase sample k and bone: what :func:`quat_slerp` computes from the pair (k, next k) of the
    model's mean quaternions alone (the far end with the shorter arc's sign, the arc angle, its sine)."""
    tab = _SLERP_TABLES.get(model)
    if tab is None:
        N = model.n_samples
        q0 = np.asarray(model.mean_quats, float)
        nxt = (np.arange(N) + 1) % N if model.periodic else np.minimum(np.arange(N) + 1, N - 1)
        q1 = q0[nxt]
        d = np.sum(q0 * q1, axis=-1, keepdims=True)
        q1 = np.where(d < 0, -q1, q1)
        th = np.arccos(np.clip(np.abs(d), -1.0, 1.0))
        s = np.sin(th)
        tab = (q0, q1, th[..., 0], s[..., 0], s[..., 0] < 1e-6)
        _SLERP_TABLES[model] = tab
    return tab


def quats_to_matrices(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) ``(w, x, y, z)`` -> rotation matrices (..., 3, 3): the formula of
    :func:`keypose_flow.mocap.rotations.quat_to_matrix`, written into one array (no stacking)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def mean_quats_at(model, k0: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``quat_slerp(mean_quats[k0], mean_quats[k0 + 1], w)`` for every bone, (R, B, 4), from the
    per-sample table (the same arithmetic, only what depends on the samples alone done once)."""
    q0, q1, th, s, lin = _slerp_table(model)
    q0, q1, th, s, lin = q0[k0], q1[k0], th[k0], s[k0], lin[k0]
    t = np.broadcast_to(np.asarray(w, float)[:, None], th.shape)
    sd = np.where(lin, 1.0, s)
    w0 = np.where(lin, 1.0 - t, np.sin((1.0 - t) * th) / sd)
    w1 = np.where(lin, t, np.sin(t * th) / sd)
    q = w0[..., None] * q0 + w1[..., None] * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _soa_tables(model):
    """The model's per-sample tables for :func:`model_joints_many`: the slerp ends as component rows
    ``(4, N, B)``, the arc angles, sines and near-zero-arc flags ``(N, B)``, and the mean and component
    vectors stacked ``(m + 1, N * F)``."""
    tab = _SOA_TABLES.get(model)
    if tab is None:
        q0, q1, th, s, lin = _slerp_table(model)
        mean = np.asarray(model.mean_vector, float)
        comps = np.asarray(model.components, float)
        tab = dict(q0=np.ascontiguousarray(np.moveaxis(q0, -1, 0)), q1=np.ascontiguousarray(np.moveaxis(q1, -1, 0)),
                   th=th, s=s, lin=lin, any_lin=bool(lin.any()),
                   basis=np.concatenate([mean[None], comps]).reshape(len(comps) + 1, -1))
        _SOA_TABLES[model] = tab
    return tab


_SOA_TABLES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _model_vectors(model, tab, a: np.ndarray, k0: np.ndarray, k1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:meth:`MotionModel.vector` (R, F): the model vector of every run of equal α rows at all N samples,
    then the two samples of every frame gathered and interpolated (a population's members share one α
    over their window's frames, so this is a few rows instead of R gathers of every component)."""
    # distinct α rows: a population's members are runs of equal rows (one point: a single run)
    if len(a) and (a == a[0]).all():
        uniq, inv = a[:1], np.zeros(len(a), np.intp)
    else:
        new_run = np.ones(len(a), bool)
        new_run[1:] = (a[1:] != a[:-1]).any(axis=1)
        uniq, inv = a[new_run], np.cumsum(new_run) - 1
    N = model.n_samples
    if len(uniq) * N > 4 * len(a):                  # α varies frame by frame: gather per frame instead
        return model.vector(np.zeros(0), np.zeros((0, a.shape[1]))) if len(a) == 0 else _vectors_per_frame(
            model, a, k0, k1, w)
    basis = tab["basis"]
    acc = uniq[:, :1] * basis[1]                    # Σ_i α_i C_i, then the mean (as MotionModel.vector)
    for i in range(1, uniq.shape[1]):
        acc += uniq[:, i:i + 1] * basis[i + 1]
    table = (basis[0] + acc).reshape(len(uniq) * N, -1)
    inv = inv.reshape(-1)
    v0 = table[inv * N + k0]
    v1 = table[inv * N + k1]
    return v0 * (1 - w)[:, None] + v1 * w[:, None]


def _vectors_per_frame(model, a, k0, k1, w):
    """:meth:`MotionModel.vector`'s arithmetic for frames whose α all differ."""
    v0 = model.mean_vector[k0] + np.einsum("nm,mnf->nf", a, model.components[:, k0])
    v1 = model.mean_vector[k1] + np.einsum("nm,mnf->nf", a, model.components[:, k1])
    return v0 * (1 - w)[:, None] + v1 * w[:, None]


def _quat_matrix_soa(w, x, y, z):
    """Rotation matrix entries ``[[m00, m01, m02], [m10, ...], ...]`` (lists of arrays) of unit quaternions
    given as component arrays (the formula of :func:`quats_to_matrices`, normalised first)."""
    n = np.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return [[1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)],
            [2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)],
            [2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)]]


def model_joints_many(model, mu: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                      skeleton=None) -> np.ndarray:
    """World joints of R frames: ``model.joints(mu, alpha, root_xy, heading, skeleton)``, batched.

    The arithmetic is :meth:`MotionModel.joints <keypose_flow.motion_model.MotionModel.joints>`'s
    (slerp of the mean quaternions, the PCA rotation vectors as quaternions, their product, matrices,
    the tree walked from the root), on arrays laid out component by component with the frames along the
    last axis ``(component, bone, frame)``: every step is a handful of whole-array operations on
    contiguous rows of R values, with no small-matrix products. The world rotations are composed one
    tree level at a time (the bones with children only), and every joint is its parent's plus its
    world offset, one level at a time.

    Parameters
    ----------
    model : MotionModel
    mu : ndarray of shape (R,)
        Phases (wrapped for a periodic model, clipped otherwise).
    alpha : ndarray of shape (R, m) or (m,)
        PCA coefficients.
    root_xy : ndarray of shape (R, 2)
        Ground reference points, metres.
    heading : ndarray of shape (R,)
        Radians about +z.
    skeleton : Skeleton, optional
        CMU-topology skeleton to pose (default the model's standard skeleton; a scaled one for a body
        scale).

    Returns
    -------
    ndarray of shape (R, B, 3)
        Metres; equal to :meth:`MotionModel.joints` up to float rounding (~1e-15 m).
    """
    mu = np.atleast_1d(np.asarray(mu, float))
    R = len(mu)
    B = model.n_bones
    tab = _soa_tables(model)
    sk = skeleton or model.skeleton
    k0, k1, w = model._bracket(mu)                                # the model's own phase bracketing
    v = _model_vectors(model, tab, model._alpha(alpha, R), k0, k1, w)      # (R, F)
    # the mean quaternions slerped per bone (mean_quats_at), components (4, R, B)
    th, sn = tab["th"][k0], tab["s"][k0]
    t = w[:, None]
    if tab["any_lin"]:
        lin = tab["lin"][k0]
        sd = np.where(lin, 1.0, sn)
        w0 = np.where(lin, 1.0 - t, np.sin((1.0 - t) * th) / sd)
        w1 = np.where(lin, t, np.sin(t * th) / sd)
    else:
        w0 = np.sin((1.0 - t) * th) / sn
        w1 = np.sin(t * th) / sn
    qb = w0 * tab["q0"][:, k0] + w1 * tab["q1"][:, k0]
    nq = np.sqrt(qb[0] * qb[0] + qb[1] * qb[1] + qb[2] * qb[2] + qb[3] * qb[3])
    aw, ax, ay, az = qb / nq
    # the PCA rotation vectors as quaternions (rotvec_to_quat)
    rx, ry, rz = np.moveaxis(v[:, :3 * B].reshape(R, B, 3) / np.asarray(model.bone_weights, float)[:, None], -1, 0)
    ang = np.sqrt(rx * rx + ry * ry + rz * rz)
    half = 0.5 * ang
    k = np.where(ang > 1e-8, np.sin(half) / np.maximum(ang, 1e-12), 0.5 - ang ** 2 / 48.0)
    bw, bx, by, bz = np.cos(half), k * rx, k * ry, k * rz
    # their product (quat_multiply) as matrices: the local rotations L (3, 3, R, B)
    m = _quat_matrix_soa(aw * bw - ax * bx - ay * by - az * bz,
                         aw * bx + ax * bw + ay * bz - az * by,
                         aw * by - ax * bz + ay * bw + az * bx,
                         aw * bz + ax * by - ay * bx + az * bw)
    L = np.empty((3, 3, R, B))
    for i in range(3):
        for j in range(3):
            L[i, j] = m[i][j]
    # the heading: the root's rotation about +z applied first
    hd = np.broadcast_to(np.asarray(heading, float), (R,))
    c, s = np.cos(hd), np.sin(hd)
    r0 = L[:2, :, :, 0].copy()                                   # (2, 3, R)
    L[0, :, :, 0] = c * r0[0] - s * r0[1]
    L[1, :, :, 0] = s * r0[0] + c * r0[1]
    offset = v[:, 3 * B:] / model.root_weight                    # (R, 3) in the heading frame
    xy = np.broadcast_to(np.asarray(root_xy, float), (R, 2))
    # world rotations, level by level: W_b = W_parent(b) L_b  ((3, 3[k], 1) x (1, 3[k], 3) summed over k)
    W = L.copy()
    for bones, parents in skeleton_levels(sk):
        W[..., bones] = (W[:, :, None, :, parents] * L[None, :, :, :, bones]).sum(axis=1)
    # joints: the parent's joint plus the world offset W_parent(b) L_b o_b, level by level
    lo = (L * np.asarray(sk.offsets, float).T[None, :, None, :]).sum(axis=1)      # (3, R, B)
    # every bone's world offset at once (column 0: the root joint, column B: zeros for the padding), then
    # the joints as running sums along the root-to-leaf paths: J_b = J_parent(b) + offset_b, the same
    # additions in the same order as one tree level at a time
    index, pos = _paths(tuple(int(p) for p in sk.parents))
    par = np.asarray(sk.parents)
    X = np.zeros((3, R, B + 1))
    X[0, :, 0] = (c * offset[:, 0] - s * offset[:, 1]) + xy[:, 0]
    X[1, :, 0] = (s * offset[:, 0] + c * offset[:, 1]) + xy[:, 1]
    X[2, :, 0] = offset[:, 2]
    X[:, :, 1:B] = (W[..., par[1:]] * lo[None, :, :, 1:]).sum(axis=1)
    J = np.cumsum(X[..., index], axis=-1).reshape(3, R, -1)[..., pos]
    return np.ascontiguousarray(np.moveaxis(J, 0, -1))
