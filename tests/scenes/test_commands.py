"""``synth`` and ``show-scene`` through ``python -m keypose_flow.commands.scenes`` (same code as the CLI)."""
import cv2

from keypose_flow.commands.scenes import main


def test_synth_then_show_scene(cmu_dir, tmp_path, capsys):
    out = tmp_path / "golf"
    assert main(["synth", "golf", "--trial", "64_08", "--out", str(out), "--frames", "6", "--seed", "2",
                 "--mocap", str(cmu_dir), "--distractors", "1"]) == 0
    assert (out / "camera.yaml").is_file() and (out / "groundtruth.h5").is_file()
    assert len(list((out / "frames").glob("*.png"))) == 6
    sheet = tmp_path / "sheet.png"
    assert main(["show-scene", str(out), "--out", str(sheet), "--n", "4", "--columns", "2"]) == 0
    img = cv2.imread(str(sheet))
    assert img.shape == (20 + 2 * 240, 2 * 320, 3)
    assert "wrote" in capsys.readouterr().out


def test_show_scene_reports_a_missing_bundle(tmp_path, capsys):
    assert main(["show-scene", str(tmp_path / "none"), "--out", str(tmp_path / "x.png")]) == 2
    assert "camera.yaml" in capsys.readouterr().err


def test_groundtruth_panel(cmu_dir, tmp_path):
    out = tmp_path / "walk"
    assert main(["synth", "walking", "--out", str(out), "--frames", "8", "--mocap", str(cmu_dir),
                 "--distractors", "0", "--boxes", "1", "--walls", "1"]) == 0
    panel = tmp_path / "panel.png"
    assert main(["show-scene", str(out), "--out", str(panel), "--panel", "3"]) == 0
    assert cv2.imread(str(panel)).shape == (20 + 240, 4 * 320, 3)
