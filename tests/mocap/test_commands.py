import cv2
import numpy as np
import pytest

from keypose_flow.commands.motion import main
from keypose_flow.motion_model import load_model, load_shipped


def test_plot_motion_writes_a_sheet(tmp_path, capsys):
    out = tmp_path / "sheet.png"
    assert main(["plot", "golf", "--out", str(out), "--components", "2", "--phases", "4"]) == 0
    img = cv2.imread(str(out))
    assert img.shape[1] == 4 * 80 and img.shape[0] > 5 * 110  # mean + 2 rows per component
    assert (img < 250).any(axis=2).mean() > 0.05  # bodies were drawn
    assert main(["plot", str(tmp_path / "none.h5"), "--out", str(out)]) == 2
    assert "no motion model" in capsys.readouterr().err


@pytest.mark.shared
def test_train_motion_writes_a_loadable_model(tmp_path, cmu_dir):
    assert main(["train", "--activity", "golf", "--mocap", str(cmu_dir), "--out", str(tmp_path)]) == 0
    m = load_model(tmp_path / "golf.h5")
    np.testing.assert_allclose(m.components, load_shipped("golf").components, atol=2e-6)
