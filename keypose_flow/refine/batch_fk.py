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


def model_joints_many(model, mu: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                      skeleton=None) -> np.ndarray:
    """World joints of R frames: ``model.joints(mu, alpha, root_xy, heading, skeleton)``, batched.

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
        Metres; equal to :meth:`MotionModel.joints` up to float rounding (~1e-12 m).
    """
    mu = np.atleast_1d(np.asarray(mu, float))
    R = len(mu)
    B = model.n_bones
    v = model.vector(mu, alpha)                                   # (R, F)
    k0, k1, w = model._bracket(mu)                                # the model's own phase bracketing
    qbar = mean_quats_at(model, k0, w)
    dq = rotvec_to_quat(v[:, :3 * B].reshape(R, B, 3) / model.bone_weights[:, None])
    local = quats_to_matrices(quat_multiply(qbar, dq))           # (R, B, 3, 3)
    Rz = rot_z(np.broadcast_to(np.asarray(heading, float), (R,)))
    local[:, 0] = np.matmul(Rz, local[:, 0])
    offset = v[:, 3 * B:] / model.root_weight                     # (R, 3) in the heading frame
    root = np.matmul(Rz, offset[:, :, None])[..., 0]
    root[:, :2] += np.broadcast_to(np.asarray(root_xy, float), (R, 2))
    return forward_kinematics_levels(skeleton or model.skeleton, root, local)
