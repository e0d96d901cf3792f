"""Key postures against frames marked by eye on the training trials (±3 frames at 120 frames/s).

Walking: marked on side-view contact sheets (lower body, 2-frame steps, windows centred at a random
offset from the detection) as the last frame at which the front (left) foot is down and the rear leg
still straight, i.e. the legs furthest apart. Golf: marked on plots of the raw hand speed (address: the
last frame of the still plateau before the take-away; top: the speed minimum between backswing and
downswing; finish: the speed minimum after the follow-through). For 64_03 the top's speed minimum is a
flat, noisy plateau (205-220, dips at 208 and 218); it was re-marked at 216 from a plot of the hands'
position in the body frame, where the backward and upward motion reverse.
"""
import numpy as np
import pytest

from keypose_flow.mocap import forward_kinematics
from keypose_flow.mocap.dataset import load_split
from keypose_flow.mocap.keyposes import find_keyposes

EYE = {
    "walking": {
        "07_01": [61, 193], "07_02": [80, 210], "07_05": [38, 233, 413], "07_09": [15, 141, 267],
        "07_10": [18, 143, 265], "07_11": [28, 160, 283], "16_15": [2, 141, 278, 418],
        "35_01": [12, 148, 284],
    },
    "golf": {  # address, top, finish
        "64_01": [141, 256, 408], "64_02": [176, 302, 447], "64_03": [96, 216, 354],
        "64_04": [106, 211, 327], "64_05": [74, 182, 320], "64_06": [81, 190, 324],
        "64_07": [88, 188, 322],
    },
}


@pytest.mark.shared
@pytest.mark.parametrize("activity", ["walking", "golf"])
def test_keyposes_agree_with_eye_marks(cmu_dir, activity):
    errs = []
    for tr in load_split(cmu_dir, activity, "train"):
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
        k = find_keyposes(activity, tr.skeleton, J, tr.fps)
        eye = np.array(EYE[activity][tr.name])
        assert len(k.frames) == len(eye), (tr.name, k.frames, eye)
        errs.append(k.frames - eye)
    errs = np.concatenate(errs)
    assert np.abs(errs).max() <= 3, errs


@pytest.mark.shared
def test_walking_keyposes_are_one_per_cycle_and_left_in_front(cmu_dir):
    from keypose_flow.mocap.keyposes import signed_stride
    for tr in load_split(cmu_dir, "walking", "test"):
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos, tr.rotations)
        k = find_keyposes("walking", tr.skeleton, J, tr.fps)
        gaps = np.diff(k.frames) / tr.fps
        assert len(k.frames) >= 2 and np.all((gaps > 0.9) & (gaps < 1.5)), (tr.name, k.frames)
        assert np.all(signed_stride(tr.skeleton, J, tr.fps)[k.frames] > 0.4)
