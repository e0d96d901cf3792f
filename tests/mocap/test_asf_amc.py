"""ASF/AMC reading: errors naming file and line, FK against an independent CMU-frame implementation,
subject heights and feet on the floor."""
import numpy as np
import pytest

from keypose_flow.mocap import MocapFormatError, forward_kinematics, load_trial, read_amc, read_asf
from keypose_flow.mocap.floor import level_trial, stance_mask
from keypose_flow.mocap.rotations import euler_to_matrix
from keypose_flow.mocap.skeleton import CMU_BONES, CMU_LENGTH_TO_M, Y_UP_TO_Z_UP

TINY_ASF = """:version 1.10
:name tiny
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name lfemur
     direction 0 -1 0
     length 7.0
     axis 0 0 20  XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
     id 2
     name ltibia
     direction 0 -1 0
     length 7.0
     axis 0 0 20  XYZ
    dof rx
    limits (-10.0 170.0)
  end
:hierarchy
  begin
    root lfemur
    lfemur ltibia
  end
"""

TINY_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 0 17 0 0 0 0
lfemur 10 0 0
ltibia 20
2
root 0 17 1 0 0 0
lfemur 12 0 0
ltibia 25
"""


def _write(tmp_path, asf=TINY_ASF, amc=TINY_AMC):
    a, m = tmp_path / "tiny.asf", tmp_path / "tiny_01.amc"
    a.write_text(asf)
    m.write_text(amc)
    return a, m


def test_tiny_trial_loads_in_metres_z_up(tmp_path):
    a, m = _write(tmp_path)
    tr = load_trial(m, a)
    assert tr.rotations.shape == (2, 3, 3) and tr.fps == 120
    np.testing.assert_allclose(tr.root_pos[0], [0, 0, 17 * CMU_LENGTH_TO_M])
    np.testing.assert_allclose(tr.root_pos[1], [0, -1 * CMU_LENGTH_TO_M, 17 * CMU_LENGTH_TO_M])
    np.testing.assert_allclose(tr.skeleton.offsets[1], [0, 0, -7 * CMU_LENGTH_TO_M])


def test_unknown_bone_names_file_and_line(tmp_path):
    a, m = _write(tmp_path, amc=TINY_AMC.replace("ltibia 25", "lhumerus 25"))
    with pytest.raises(MocapFormatError, match=rf"tiny_01.amc:10: bone 'lhumerus' is not a bone"):
        load_trial(m, a)


def test_truncated_frame_names_file_and_line(tmp_path):
    a, m = _write(tmp_path, amc="\n".join(TINY_AMC.splitlines()[:-1]) + "\n")
    with pytest.raises(MocapFormatError, match=r"tiny_01.amc:7: frame 2 is truncated: no values for ltibia"):
        load_trial(m, a)


def test_wrong_value_count_and_non_numbers(tmp_path):
    a, m = _write(tmp_path, amc=TINY_AMC.replace("lfemur 12 0 0", "lfemur 12 0"))
    with pytest.raises(MocapFormatError, match=r":9: bone 'lfemur' has 2 values"):
        load_trial(m, a)
    a, m = _write(tmp_path, amc=TINY_AMC.replace("ltibia 20", "ltibia abc"))
    with pytest.raises(MocapFormatError, match=r":6: non-numeric"):
        load_trial(m, a)


def test_bad_hierarchy_names_line(tmp_path):
    a, m = _write(tmp_path, asf=TINY_ASF.replace("lfemur ltibia\n", "lfemur lfoot\n"))
    with pytest.raises(MocapFormatError, match=r"tiny.asf:\d+: hierarchy names bone 'lfoot'"):
        read_asf(a)


def _reference_fk(asf_path, amc_path):
    """Independent CMU-frame FK straight from the files (y-up, file units), then to metres z-up."""
    skel = read_asf(asf_path)
    values, _ = read_amc(amc_path, skel)
    A = Y_UP_TO_Z_UP
    T = next(iter(values.values())).shape[0]
    deg = np.pi / 180
    J = np.zeros((T, skel.n_bones, 3))
    W = np.zeros((T, skel.n_bones, 3, 3))
    rv = values["root"]
    W[:, 0] = euler_to_matrix(rv[:, 3:] * deg, "xyz")
    J[:, 0] = rv[:, :3]
    for b in range(1, skel.n_bones):
        C = A.T @ skel.axis_frame[b]  # ASF axis matrix, CMU frame
        dofs = [d for d in skel.dofs[b]]
        M = euler_to_matrix(values[skel.bone_names[b]] * deg, "".join(d[1] for d in dofs)) \
            if dofs else np.eye(3)
        W[:, b] = W[:, skel.parents[b]] @ C @ M @ C.T
        d_file = A.T @ skel.offsets[b] / CMU_LENGTH_TO_M
        J[:, b] = J[:, skel.parents[b]] + W[:, b] @ d_file
    return J @ A.T * CMU_LENGTH_TO_M


SUBJECTS = [("walking/16_15.amc", "walking/16.asf"), ("walking/35_01.amc", "walking/35.asf"),
            ("walking/07_01.amc", "walking/07.asf"), ("walking/07_03.amc", "walking/07.asf"),
            ("golf/64_01.amc", "golf/64.asf")]


@pytest.mark.shared
def test_fk_reproduces_cmu_frame_reference(cmu_dir):
    amc, asf = cmu_dir / "walking/07_01.amc", cmu_dir / "walking/07.asf"
    tr = load_trial(amc, asf)
    J, W = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
    assert tr.skeleton.bone_names == CMU_BONES
    np.testing.assert_allclose(J, _reference_fk(asf, amc), atol=1e-9)
    np.testing.assert_allclose(W @ np.swapaxes(W, -1, -2), np.broadcast_to(np.eye(3), W.shape), atol=1e-9)


@pytest.mark.shared
@pytest.mark.parametrize("amc,asf", SUBJECTS)
def test_heights_and_feet_on_floor_in_stance(cmu_dir, amc, asf):
    tr, fit = level_trial(load_trial(cmu_dir / amc, cmu_dir / asf))
    s = tr.skeleton
    assert 1.50 <= s.height() <= 1.65, s.height()
    J, _ = forward_kinematics(s, tr.root_pos, tr.rotations)
    st = stance_mask(s, J, tr.fps)
    assert st.any(axis=0).all()
    ball = np.stack([J[:, s.index("lfoot"), 2], J[:, s.index("rfoot"), 2]], axis=1)[st]
    # the ball of the stance foot is within a few cm of the floor (z = 0)
    assert -0.025 < np.percentile(ball, 2) and np.percentile(ball, 98) < 0.07, (ball.min(), ball.max())
    assert fit.tilt_deg < 1.5
    # the head stays above 1.4 m and the root between 0.85 and 1.1 m
    assert J[:, s.index("head"), 2].min() > 1.4
    assert 0.85 < J[:, 0, 2].min() and J[:, 0, 2].max() < 1.1


@pytest.mark.shared
def test_floor_tilt_of_07_03_is_removed(cmu_dir):
    raw = load_trial(cmu_dir / "walking/07_03.amc", cmu_dir / "walking/07.asf")
    lev, fit = level_trial(raw)
    assert 0.8 < fit.tilt_deg < 1.4  # README: about 1.1°
    s = raw.skeleton
    rise = []
    for tr in (raw, lev):
        J, _ = forward_kinematics(s, tr.root_pos, tr.rotations)
        st = stance_mask(s, J, tr.fps)
        r = []
        for k, bone in enumerate(["lfoot", "rfoot", "ltibia", "rtibia"]):
            p = J[st[:, k % 2], s.index(bone)]
            r.append(abs(np.polyfit(p[:, 1], p[:, 2], 1)[0]) * np.ptp(p[:, 1]))  # walk along -y
        rise.append(np.mean(r))
    assert rise[0] > 0.02 and rise[1] < 0.012, rise
