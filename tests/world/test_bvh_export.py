"""BVH export of a poses artefact: upright (y up), world trajectory, standard skeleton, exact re-read."""
from __future__ import annotations

import json

import numpy as np
import pytest

from keypose_flow.mocap import forward_kinematics, markers_from_joints
from keypose_flow.mocap.bvh import WORLD_TO_BVH, parse_bvh, poses_to_bvh, read_bvh_world
from keypose_flow.mocap.standard import standard_skeleton
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.poses import poses_artefact

#: Blender's BVH importer defaults (Forward -Z, Up Y): file (x, y, z) -> Blender (x, -z, y)
BLENDER_IMPORT = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


@pytest.fixture(scope="module")
def walk_poses():
    """A walk along a quarter circle (radius 4 m, centre (2, -1)) at 25 fps, first/last 5 frames invalid."""
    model = load_shipped("walking")
    T = 60
    alpha = np.tile(model.train_coeffs[0], (T, 1))
    L, D = model.stride_length(alpha[0])[0], model.cycle_duration(alpha[0])[0]
    s = np.arange(T) / 25.0 * L / D                         # arc length, metres
    ang = s / 4.0
    xy = np.stack([2 + 4 * np.cos(ang), -1 + 4 * np.sin(ang)], 1)
    heading = ang + np.pi / 2
    phase = (np.arange(T) / 25.0 / D) % 1.0
    valid = np.ones(T, bool)
    valid[:5] = valid[-5:] = False
    return model, poses_artefact(model, phase, alpha, xy, heading, valid)


@pytest.mark.parametrize("units", ["m", "cm"])
def test_bvh_reread_matches_joints_and_markers(tmp_path, walk_poses, units):
    model, poses = walk_poses
    out = poses_to_bvh(poses, fps=25.0, skeleton=model.skeleton, units=units, name="walk.bvh")
    assert (out.first_frame, out.n_frames) == (5, 50) and out.fk_error_m < 1e-9
    (tmp_path / "walk.bvh").write_bytes(out.bvh)
    tr = read_bvh_world(tmp_path / "walk.bvh", units=units)
    back = read_bvh_world(out.bvh, units=units)                         # from the bytes, no file
    np.testing.assert_array_equal(back.rotations, tr.rotations)
    assert tr.fps == pytest.approx(25.0)
    np.testing.assert_allclose(tr.skeleton.offsets, model.skeleton.offsets, atol=1e-9)   # rest pose
    J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
    M = markers_from_joints(tr.skeleton, J)
    assert np.abs(J - poses["joints"][5:55]).max() < 1e-3
    assert np.abs(M - poses["markers"][5:55]).max() < 1e-3
    assert np.linalg.norm(M - poses["markers"][5:55], axis=-1).max() < 1e-6              # in fact exact
    side = json.loads(out.sidecar)
    assert side["units"] == units and side["first_frame"] == 5 and side["up"] == "+y"
    assert side["file"] == "walk.bvh"


def test_bvh_is_upright_in_world_coordinates(walk_poses):
    model, poses = walk_poses
    b = parse_bvh(poses_to_bvh(poses, fps=25.0, units="cm").bvh)
    # the root channels are the world trajectory, y up, centimetres
    root_file = b.frames[:, :3]
    np.testing.assert_allclose(root_file, poses["root_pos"][5:55] @ WORLD_TO_BVH.T * 100, atol=1e-6)
    assert 80 < root_file[:, 1].mean() < 110                                  # hips ~0.9 m above the ground
    # the rest pose stands up along +y: head above the root above the feet
    R, t = b.local_transforms()
    rest = np.zeros((len(b.names), 3))
    for j, p in enumerate(b.parents):
        if p >= 0:
            rest[j] = rest[p] + b.offsets[j]
    head = b.names.index("head")
    foot = b.names.index("ltoes")
    assert rest[head, 1] > 40 and rest[foot, 1] < -80
    # what Blender shows with its default import axes is our world frame
    G = np.zeros_like(R)
    P = np.zeros(R.shape[:2] + (3,))
    for j, p in enumerate(b.parents):
        G[:, j] = R[:, j] if p < 0 else G[:, p] @ R[:, j]
        P[:, j] = t if p < 0 else P[:, p] + np.einsum("tij,j->ti", G[:, p], b.offsets[j])
    sk = standard_skeleton()
    world_in_blender = P[:, 1:] @ BLENDER_IMPORT.T / 100                       # joint starts
    np.testing.assert_allclose(world_in_blender, poses["joints"][5:55][:, sk.parents[1:]], atol=1e-6)


def test_bvh_export_refuses_the_wrong_skeleton(walk_poses):
    model, poses = walk_poses
    with pytest.raises(ValueError, match="skeleton the poses were posed on"):
        poses_to_bvh(poses, 25.0, skeleton=model.skeleton.scaled(1.1))
    with pytest.raises(ValueError, match="no valid frame"):
        poses_to_bvh(dict(poses, valid=np.zeros(60, bool)), 25.0)
    with pytest.raises(ValueError, match="units"):
        poses_to_bvh(poses, 25.0, units="inch")
