import numpy as np
import pytest

from keypose_flow.mocap import MocapFormatError, forward_kinematics, load_trial
from keypose_flow.mocap.bvh import read_bvh, write_bvh
from keypose_flow.mocap.standard import standard_skeleton


def _random_motion(T=20, seed=0):
    rng = np.random.default_rng(seed)
    s = standard_skeleton()
    rot = rng.normal(size=(T, s.n_bones, 3)) * 0.8
    if T > 4:
        rot[3] = 0.0
        rot[4, 5] = [0.0, np.pi / 2, 0.0]  # gimbal lock of the ZYX angles
    root = rng.normal(size=(T, 3)) + [0, 0, 1]
    return s, root, rot


@pytest.mark.parametrize("up,units", [("y", 1.0), ("z", 100.0)])
def test_bvh_round_trip_exact(tmp_path, up, units):
    s, root, rot = _random_motion()
    p = tmp_path / "m.bvh"
    write_bvh(p, s, root, rot, fps=120.0, up=up, units_per_metre=units)
    tr = read_bvh(p).to_trial(up=up, units_per_metre=units)
    assert tr.skeleton.bone_names == s.bone_names and tr.fps == pytest.approx(120.0)
    np.testing.assert_array_equal(tr.skeleton.parents, s.parents)
    np.testing.assert_allclose(tr.skeleton.offsets, s.offsets, atol=1e-9)
    J0, W0 = forward_kinematics(s, root, rot)
    J1, W1 = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
    assert np.abs(J1 - J0).max() < 1e-6
    assert np.abs(W1 - W0).max() < 1e-6


def test_bvh_generic_reader_fk_matches(tmp_path):
    """The generic channel parser (any order) agrees: joint positions from the raw BVH transforms."""
    s, root, rot = _random_motion(5, seed=2)
    p = tmp_path / "m.bvh"
    write_bvh(p, s, root, rot, fps=30.0, up="z")
    b = read_bvh(p)
    R, t = b.local_transforms()
    G = np.zeros_like(R)
    P = np.zeros(R.shape[:2] + (3,))
    for j, par in enumerate(b.parents):
        G[:, j] = R[:, j] if par < 0 else G[:, par] @ R[:, j]
        P[:, j] = t if par < 0 else P[:, par] + np.einsum("tij,j->ti", G[:, par], b.offsets[j])
    J, _ = forward_kinematics(s, root, rot)
    # BVH joint j sits at the start of bone j = the end of its parent bone
    np.testing.assert_allclose(P[:, 1:], J[:, s.parents[1:]], atol=1e-6)


def test_bvh_errors_name_file_and_line(tmp_path):
    s, root, rot = _random_motion(3)
    p = tmp_path / "m.bvh"
    write_bvh(p, s, root, rot, fps=30.0)
    text = p.read_text().splitlines()
    (tmp_path / "cut.bvh").write_text("\n".join(text[:-1]) + "\n")
    with pytest.raises(MocapFormatError, match=r"cut.bvh:\d+: 'Frames: 3' but 2 frames"):
        read_bvh(tmp_path / "cut.bvh")
    bad = list(text)
    bad[-1] = " ".join(bad[-1].split()[:-1])
    (tmp_path / "short.bvh").write_text("\n".join(bad) + "\n")
    with pytest.raises(MocapFormatError, match=rf"short.bvh:{len(bad)}: frame 2 has"):
        read_bvh(tmp_path / "short.bvh")


@pytest.mark.shared
def test_bvh_round_trip_of_a_cmu_trial(tmp_path, cmu_dir):
    tr = load_trial(cmu_dir / "golf/64_01.amc", cmu_dir / "golf/64.asf")
    p = tmp_path / "64_01.bvh"
    write_bvh(p, tr.skeleton, tr.root_pos, tr.rotations, tr.fps)
    back = read_bvh(p).to_trial()
    J0, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
    J1, _ = forward_kinematics(back.skeleton, back.root_pos, back.rotations)
    assert np.abs(J1 - J0).max() < 1e-6
