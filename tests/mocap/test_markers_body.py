import numpy as np
import pytest

from keypose_flow.body import PART_NAMES, standard_body
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.mocap import (MARKER_NAMES, forward_kinematics, heading_from_joints, load_trial,
                                markers_from_joints)
from keypose_flow.mocap.rotations import rot_z, matrix_to_rotvec
from keypose_flow.mocap.standard import STANDARD_HEIGHT, derive_standard_offsets, standard_skeleton, \
    STANDARD_OFFSETS
from keypose_flow.render.parts import render_labels


def _rest(heading=0.0):
    s = standard_skeleton()
    rot = np.zeros((1, s.n_bones, 3))
    # the rest pose faces -y (heading -π/2); turn it to face `heading`
    rot[0, 0] = matrix_to_rotvec(rot_z(heading + np.pi / 2))
    J, _ = forward_kinematics(s, np.array([[0.0, 0.0, 0.95]]), rot)
    return s, J


def test_markers_mapping_and_order():
    s, J = _rest(-np.pi / 2)  # the unrotated rest pose
    M = markers_from_joints(s, J)
    assert M.shape == (1, 15, 3) and len(MARKER_NAMES) == 15
    n = {k: i for i, k in enumerate(MARKER_NAMES)}
    np.testing.assert_allclose(M[0, n["l_knee"]], J[0, s.index("lfemur")])
    np.testing.assert_allclose(M[0, n["pelvis"]], 0.5 * (M[0, n["l_hip"]] + M[0, n["r_hip"]]))
    assert M[0, n["l_shoulder"], 0] > 0.1 and M[0, n["r_shoulder"], 0] < -0.1  # left is +x at rest
    assert M[0, n["head"], 2] > M[0, n["thorax"], 2] > M[0, n["pelvis"], 2] > M[0, n["l_knee"], 2] \
        > M[0, n["l_ankle"], 2]


@pytest.mark.parametrize("heading", [-2.5, -np.pi / 2, 0.0, 1.0, 3.0])
def test_heading_convention(heading):
    s, J = _rest(heading)
    np.testing.assert_allclose(heading_from_joints(s, J), [heading], atol=1e-9)


def test_standard_skeleton_height():
    assert 1.5 < STANDARD_HEIGHT < 1.65
    assert abs(standard_skeleton(1.1).height() - 1.1 * STANDARD_HEIGHT) < 1e-9


@pytest.mark.shared
def test_standard_offsets_table_matches_derivation(cmu_dir):
    np.testing.assert_allclose(STANDARD_OFFSETS, derive_standard_offsets(cmu_dir), atol=6e-5)


@pytest.mark.shared
def test_heading_follows_walking_direction(cmu_dir):
    tr = load_trial(cmu_dir / "walking/07_01.amc", cmu_dir / "walking/07.asf")
    J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
    h = heading_from_joints(tr.skeleton, J)
    d = J[-1, 0, :2] - J[0, 0, :2]
    travel = np.arctan2(d[1], d[0])
    mean_h = np.angle(np.mean(np.exp(1j * h)))
    assert abs(np.angle(np.exp(1j * (mean_h - travel)))) < np.radians(10)


def test_body_segments_vectorised_and_radii():
    body = standard_body()
    assert body.part_names == PART_NAMES and body.radii.shape == (len(PART_NAMES), 2)
    assert np.all((body.radii > 0.02) & (body.radii < 0.2))
    s, J = _rest()
    seg = body.segments(np.repeat(J, 4, axis=0))
    assert seg.shape == (4, body.n_parts, 2, 3)
    np.testing.assert_allclose(body.segments(J[0]), seg[0])
    np.testing.assert_allclose(standard_body(1.2).radii, 1.2 * body.radii)
    assert standard_body(hands=True).n_parts == body.n_parts + 2
    thigh = seg[0, body.part_names.index("l_thigh")]
    np.testing.assert_allclose(thigh[0], J[0, s.index("lhipjoint")])


def test_body_renders_as_one_person_of_the_right_size(tmp_path):
    """Front and side views of the standard body in the rest pose: one connected silhouette whose
    pixel height matches the stature, every part visible from the front."""
    import cv2
    body = standard_body(hands=True)
    s, J = _rest(heading=0.0)  # faces +x
    seg = body.segments(J[0])
    f, dist = 2400.0, 30.0  # distant camera: nearly orthographic
    tiles = []
    for az, name in ((0.0, "front"), (np.pi / 2, "side")):
        eye = np.array([dist * np.cos(az), dist * np.sin(az), 0.85])
        R, t = look_at(eye, np.array([0.0, 0.0, 0.85]))
        cam = Camera(intrinsics(f, 200, 200), R, t, 200, 200)
        lab = render_labels(seg, body.radii, cam)
        n, _ = cv2.connectedComponents((lab > 0).astype(np.uint8))
        assert n == 2, f"{name}: silhouette splits into {n - 1} pieces"
        rows = np.flatnonzero((lab > 0).any(axis=1))
        h_px = rows[-1] - rows[0] + 1
        # the caps add ~4 cm above the head end and ~4 cm below the sole points
        assert abs(h_px - f * (STANDARD_HEIGHT + 0.08) / dist) < 6, (name, h_px)
        if name == "front":
            assert set(np.unique(lab)) == set(range(body.n_parts + 1))
            cols = np.flatnonzero((lab > 0).any(axis=0))
            span = (cols[-1] - cols[0] + 1) * dist / f  # T-pose arm span in metres
            assert 1.4 < span < 1.8
        tiles.append(lab)
    from keypose_flow.mocap.figures import part_palette
    cv2.imwrite(str(tmp_path / "body.png"), part_palette(body.n_parts)[np.concatenate(tiles, 1)])
