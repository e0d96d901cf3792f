"""Held-out reconstruction error (root-relative HumanEva markers, mm) for m = 1, 3, 5, 8.

Targets: walking < 60 mm, golf < 80 mm at m = 5. The golf training set has 7 swings, so at most 6
components exist (m = 8 is reported as 6).
"""
import numpy as np
import pytest

from keypose_flow.mocap.dataset import load_split
from keypose_flow.mocap.reconstruction import reconstruct_trials
from keypose_flow.motion_model import train_motion_model

TARGET = {"walking": 60.0, "golf": 80.0}


@pytest.mark.shared
@pytest.mark.slow  # ~10 s: reads and reconstructs the held-out CMU trials
@pytest.mark.parametrize("activity", ["walking", "golf"])
def test_held_out_reconstruction(cmu_dir, activity):
    model = train_motion_model(cmu_dir, activity, "train", n_components=8)
    test = load_split(cmu_dir, activity, "test")
    names = {t.name for t in test}
    assert names == ({"07_03", "05_01"} if activity == "walking" else {"64_08", "64_09", "64_10"})
    errors = {}
    for m in (1, 3, 5, 8):
        fits = reconstruct_trials(model.truncated(min(m, model.n_components)), test)
        assert {f.name.split(":")[0] for f in fits} == names
        errors[m] = float(np.mean([f.error_mm for f in fits]))
        assert all(f.error_mm <= f.projection_error_mm + 1e-9 for f in fits)
    print(activity, {k: round(v, 1) for k, v in errors.items()})
    assert errors[5] < TARGET[activity]
    assert errors[8] <= errors[1] + 1e-6
