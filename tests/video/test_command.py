"""``keypose-flow video``: the run it stands for, input errors (exit 2), and the camera.yaml it writes
(an ordinary bundle camera.yaml whose homography is the scene's, in the original video's pixels)."""
import argparse
from pathlib import Path

import cv2
import numpy as np
import pytest

from keypose_flow.camera import apply_homography, intrinsics, look_at, Camera
from keypose_flow.commands.video import pipeline_path, run_args, write_bundle_camera
from keypose_flow.persons.fit import scale_matrix
from keypose_flow.scenes.bundle import read_bundle

ROOT = Path(__file__).resolve().parents[2]


def _args(**kw):
    base = dict(clip="clip.mp4", activity="walking", out=None, camera=None, stature=1.7, views=None, set=None,
                cache=None, jobs=None, verbose=0)
    base.update(kw)
    return argparse.Namespace(**base)


def test_run_args(tmp_path):
    argv = run_args(_args(clip=str(tmp_path / "my walk.mp4")))
    assert argv[:2] == ["run", str(ROOT / "pipelines" / "walking_video.yaml")]
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert f'scene.video="{tmp_path / "my walk.mp4"}"' in sets and f'out.path="{Path("out") / "my walk"}"' in sets
    argv = run_args(_args(activity="golf", out="res", views="six", camera="c/camera.yaml", stature=1.62,
                          set=["refine.maxfev=10"], cache="cc", jobs=2))
    sets = [argv[i + 1] for i, a in enumerate(argv) if a == "--set"]
    assert argv[1].endswith("golf_video.yaml") and 'out.path="res"' in sets and "templates.views=six" in sets
    assert "scene.stature_m=1.62" in sets and "refine.maxfev=10" in sets and any(s.startswith("scene.bundle=") for s in sets)
    assert argv[-4:] == ["--cache", "cc", "--jobs", "2"]
    assert pipeline_path("walking").is_file() and pipeline_path("golf").is_file()


def test_jobs_one_is_passed_on_and_no_jobs_means_runs_default():
    # `--jobs 1` (one stage at a time) must reach `run`, whose own default is the core count; before, the
    # command dropped any value <= 1, so "-j 1" ran on every core
    argv = run_args(_args(jobs=1))
    assert argv[-2:] == ["--jobs", "1"]
    assert "--jobs" not in run_args(_args(jobs=None))
    from keypose_flow.cli import build_parser
    ns = build_parser().parse_args(["video", "clip.mp4"])
    assert ns.jobs is None
    assert run_args(ns)[-2:] != ["--jobs", "1"]


def test_input_errors_exit_2(tmp_path, capsys):
    from keypose_flow.cli import main
    assert main(["video", str(tmp_path / "none.mp4")]) == 2
    assert "not found" in capsys.readouterr().err
    clip = tmp_path / "c.mp4"
    clip.write_bytes(b"x")
    assert main(["video", str(clip), "--stature", "4"]) == 2


def test_written_camera_yaml_is_a_bundle(tmp_path):
    W, H = 640, 360
    K = intrinsics(600.0, W, H)
    R, t = look_at(np.array([0.0, -8.0, 1.6]), np.array([0.0, 0.0, 0.8]))
    Hg = Camera(K, R, t, W, H).ground_homography()
    clip = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (W, H))
    for _ in range(3):
        vw.write(np.full((H, W, 3), 100, np.uint8))
    vw.release()
    s = 0.25
    S = scale_matrix(s)
    scene = {"K": S @ K, "H_ground_ref": S @ Hg, "scale": s, "width": 160, "height": 90, "original_width": W,
             "original_height": H, "ref_frame": 0, "fps": 25.0, "static_camera": True, "name": "clip",
             "persons": {"boxes": np.tile([300.0, 150.0, 340.0, 280.0], (3, 1))},
             "camera_estimate": {"f_px": 600.0, "horizon_v": 170.0, "camera_height_m": 1.6, "stature_m": 1.7}}
    out = tmp_path / "out" / "clip"
    cam = write_bundle_camera(scene, clip, out)
    assert cam.read_text().startswith("# camera estimated")
    back = read_bundle(out)
    assert back["frames"].shape == (3, H, W, 3) and np.allclose(back["K"], K)
    X = np.array([[[0.0, 0.0], [1.0, 2.0], [-1.0, 3.0]]])
    a = apply_homography(back["H_ground_ref"], X)
    b = apply_homography(Hg, X)
    assert np.abs(a - b).max() < 0.05


@pytest.mark.parametrize("name", ["walking_video.yaml", "golf_video.yaml", "walking.yaml"])
def test_person_first_detector_gets_the_person_track(name, tmp_path):
    # #16 item 3: in every person-first pipeline the detector searches within the person's track (golf_video's
    # detector searched the whole frame before) and the on-track filter reads the same track
    from keypose_flow.engine.runner import prepare
    pipe = prepare(str(ROOT / "pipelines" / name), cache_dir=tmp_path)
    stages = pipe.pipeline.stages
    det = stages["detect"]
    assert det.inputs.get("persons", (None,))[0] == "persons", det.inputs
    assert stages["on_track"].inputs["persons"][0] == "persons"
