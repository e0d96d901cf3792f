"""camera.yaml without ground points: partial cameras (focal_px, horizon_v, camera_height_m), the
estimate written as a camera.yaml the bundle reader accepts, and ground points outside the image."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml

from keypose_flow.calibration import camera_from_horizon, estimate_camera, write_estimate_yaml
from keypose_flow.camera import apply_homography
from keypose_flow.scenes.bundle import BundleError, read_bundle, read_camera_yaml

from .calib_scenes import SCENES, pair_homographies, scene


def _bundle(tmp_path, doc, W=320, H=240, T=2):
    b = tmp_path / "b"
    (b / "frames").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(T):
        cv2.imwrite(str(b / "frames" / f"{i:06d}.png"), rng.integers(0, 255, (H, W, 3), dtype=np.uint8))
    (b / "camera.yaml").write_text(yaml.safe_dump(doc))
    return b


def test_partial_camera_fixes_the_ground(tmp_path):
    b = _bundle(tmp_path, {"fps": 25, "focal_px": 400, "horizon_v": 50.5, "camera_height_m": 1.8})
    spec = read_camera_yaml(b)
    assert spec.partial_camera() == {"focal_px": 400.0, "horizon_v": 50.5, "camera_height_m": 1.8}
    assert not spec.has_ground
    s = read_bundle(b)
    _, _, _, Hg = camera_from_horizon(400.0, 50.5, 1.8, 320, 240)
    np.testing.assert_allclose(s["H_ground_ref"], Hg, atol=1e-9)
    assert s["ref_frame"] == 0 and s["static_camera"] and s["K"][0, 0] == 400
    assert "camera_estimate" not in s


def test_incomplete_partial_camera_names_what_is_missing(tmp_path):
    b = _bundle(tmp_path, {"fps": 25, "focal_px": 400})
    with pytest.raises(BundleError, match="needs 'ground'.*missing: horizon_v, camera_height_m"):
        read_bundle(b, camera_from_person=False)
    # with the person: these frames are noise, nobody to estimate from
    with pytest.raises(BundleError, match="missing: horizon_v, camera_height_m"):
        read_bundle(b)


@pytest.mark.parametrize("doc, match", [
    ({"fps": 25, "camera_height_m": -1.0}, "camera_height_m must be positive"),
    ({"fps": 25, "stature_m": 17.0}, "stature_m is the person's height"),
    ({"fps": 25, "horizon_v": "high"}, "horizon_v' must be a number"),
    ({"fps": 25, "person": {"frame": 3}}, "'person' must be"),
    ({"fps": 25, "person": {"frame": 3, "box": [10, 10, 5, 40]}}, "u1 > u0"),
])
def test_bad_partial_values(tmp_path, doc, match):
    with pytest.raises(BundleError, match=match):
        read_camera_yaml(_bundle(tmp_path, doc))


def test_person_hint_is_read(tmp_path):
    spec = read_camera_yaml(_bundle(tmp_path, {"fps": 25, "person": {"frame": 4, "box": [10, 20, 40, 100]}}))
    assert spec.person["frame"] == 4 and spec.person["box"].tolist() == [10, 20, 40, 100]


QUAD = [{"image": [100, 200], "ground": [-1, 0]}, {"image": [220, 200], "ground": [1, 0]},
        {"image": [190, 120], "ground": [1, 3]}, {"image": [130, 120], "ground": [-1, 3]}]


def test_ground_points_outside_the_image_are_named(tmp_path):
    pts = [dict(p) for p in QUAD]
    pts[2] = {"image": [330.0, 120.0], "ground": [1, 3]}
    with pytest.raises(BundleError, match=r"ground.points\[2\] image \[330, 120\] is outside the 320x240"):
        read_camera_yaml(_bundle(tmp_path, {"fps": 25, "width": 320, "height": 240,
                                             "ground": {"points": pts}}))
    # without width/height in the file: checked against the video's size
    with pytest.raises(BundleError, match=r"ground.points\[2\].*outside the 320x240"):
        read_bundle(_bundle(tmp_path, {"fps": 25, "ground": {"points": pts}}))
    assert read_bundle(_bundle(tmp_path, {"fps": 25, "ground": {"points": QUAD}}))["H_ground_ref"].shape == (3, 3)


@pytest.mark.parametrize("spec", [SCENES[0], SCENES[4]])
def test_written_estimate_reads_back(tmp_path, spec):
    sc = scene(*spec)
    W, H = sc["width"], sc["height"]
    Hp = None if sc["static"] else pair_homographies(sc)
    est = estimate_camera(sc["person_box"].astype(float), W, H, static=sc["static"], H_pair=Hp,
                          assume_focal_px=float(max(W, H)))
    assert est.success
    T = est.ref_frame + 1
    b = _bundle(tmp_path, {}, W, H, T=T)
    y = write_estimate_yaml(b, est, name="est", fps=25.0)
    text = y.read_text()
    assert text.startswith("# camera.yaml estimated from the person")
    if sc["static"]:
        assert "ASSUMED (not estimated): focal_px" in text
    s = read_bundle(b)
    assert s["name"] == "est" and s["ref_frame"] == est.ref_frame and s["static_camera"] == sc["static"]
    np.testing.assert_allclose(s["K"], est.K, rtol=1e-5)
    g = np.array([[-2.0, 4.0], [1.0, 8.0], [0.0, 12.0], [3.0, 6.0]])
    np.testing.assert_allclose(apply_homography(s["H_ground_ref"], g), apply_homography(est.H_ground_ref, g),
                               atol=0.05)


def test_failed_estimate_is_not_written(tmp_path):
    est = estimate_camera(np.full((30, 4), np.nan), 320, 240)
    assert not est.success
    with pytest.raises(ValueError, match="nothing to write"):
        write_estimate_yaml(tmp_path / "x", est)


@pytest.mark.shared
@pytest.mark.slow
def test_calibrate_command_on_the_golf_clip(golf_video, tmp_path, capsys):
    """A golfer standing still: with --strict the command says what is missing (exit 1); without, it
    falls back as ``keypose-flow video`` does (a camera at eye height) and says so; with focal length
    and horizon given it writes a camera.yaml the bundle reader accepts and a check image."""
    from keypose_flow.cli import main

    out = tmp_path / "golf"
    args = ["calibrate", str(golf_video), "--hold", "--width-factor", "0.7", "--out", str(out)]
    assert main(args + ["--strict"]) == 1
    assert not (out / "camera.yaml").exists()
    capsys.readouterr()
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "warning camera_assumed" in printed and "eye height" in printed
    assert (out / "camera.yaml").is_file()
    assert main(args + ["--focal", "700", "--horizon", "188"]) == 0
    assert (out / "check.png").is_file()
    s = read_bundle(out, stop=2)
    assert s["K"][0, 0] == pytest.approx(700) and s["width"] == 354
    text = (out / "camera.yaml").read_text()
    assert "given: focal_px, horizon_v" in text
    spec = read_camera_yaml(out)
    assert spec.stature_m == pytest.approx(1.70)


def test_check_image_draws_grid_horizon_and_poles():
    from keypose_flow.calibration.check import draw_check_image

    sc = scene(*SCENES[4])
    W, H = sc["width"], sc["height"]
    est = estimate_camera(sc["person_box"].astype(float), W, H, static=False, H_pair=pair_homographies(sc))
    img = np.full((H, W, 3), 80, np.uint8)
    out = draw_check_image(img, est, sc["person_box"].astype(float))
    assert out.shape == img.shape and out.dtype == np.uint8 and not np.shares_memory(out, img)
    row = int(round(est.horizon_v))
    magenta = (out[..., 0] > 180) & (out[..., 1] < 120) & (out[..., 2] > 180)
    assert magenta[max(row - 3, 0):row + 4, W // 2].any()           # the horizon line
    below = out[row + 10:, :, :].astype(int)
    assert (np.abs(below - 80).sum(axis=2) > 60).mean() > 0.02     # grid lines on the ground
    with pytest.raises(ValueError, match="nothing to draw"):
        draw_check_image(img, estimate_camera(np.full((30, 4), np.nan), W, H))
