"""keypose_flow.placement.golf: the golfer's size from the matched templates' heights at the camera's depth."""
import numpy as np
import pytest

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.detect.bank_camera import bank_geometry
from keypose_flow.placement.golf import golf_body_scale, key_statures


def _camera(height=2.0, distance=6.0, f=420.0):
    R, t = look_at(np.array([0.5, -distance, height]), np.array([0.0, 0.0, 0.9]))
    K = intrinsics(f, 320, 240)
    return K, ground_homography(K, R, t)


@pytest.mark.parametrize("height,distance,stature", [(0.8, 8.0, 0.9), (2.0, 6.0, 1.0), (4.0, 4.5, 1.12)])
def test_the_bank_s_own_template_height_gives_back_the_stature(height, distance, stature):
    # the bank (bank_camera) sizes a body of stature s at the golfer's ground point to height_px; the
    # template of that height, matched there, says s
    K, Hg = _camera(height, distance)
    g = np.array([[0.3, 0.2], [0.25, 0.3]])
    h = [bank_geometry(K, Hg, 320, 240, apply_homography(Hg, p[None, None])[0, 0],
                       stature_range=(stature, stature)).height_px[0] for p in g]
    np.testing.assert_allclose(key_statures(K, Hg, g, np.array(h)), stature, rtol=1e-9)
    # one homography per key (a moving camera) gives the same
    np.testing.assert_allclose(key_statures(K, np.stack([Hg, Hg]), g, np.array(h)), stature, rtol=1e-9)


def test_key_statures_marks_what_it_cannot_measure():
    K, Hg = _camera()
    s = key_statures(K, Hg, np.array([[0.0, 0.0], [np.nan, 0.0]]), np.array([80.0, 80.0]))
    assert np.isfinite(s[0]) and np.isnan(s[1])
    with pytest.raises(ValueError, match="one row per key"):
        key_statures(K, Hg, np.zeros((2, 2)), np.ones(3))


def test_golf_body_scale_median_weight_bounds():
    r = golf_body_scale(np.array([0.88, 0.89, 0.95]))
    assert r.success and r.body_scale == pytest.approx(0.89)
    assert golf_body_scale(np.array([0.81, 0.81, np.nan]), weight=0.5).body_scale == pytest.approx(0.9)
    assert golf_body_scale(np.array([1.5, 1.6, 1.4])).body_scale == pytest.approx(1.2)        # clipped
    none = golf_body_scale(np.array([np.nan, np.nan]))
    assert not none.success and none.body_scale == 1.0


@pytest.mark.parametrize("name", ["golf.yaml", "golf_eval.yaml", "golf_video.yaml", "golf_real.yaml"])
def test_every_golf_pipeline_refines_the_sized_golfer(name, tmp_path):
    from pathlib import Path

    from keypose_flow.engine.runner import prepare
    root = Path(__file__).resolve().parents[2]
    pl = prepare(str(root / "pipelines" / name), cache_dir=tmp_path / "cache").pipeline
    sized = [sid for sid, st in pl.stages.items() if st.plugin_id == "placement/golf_size"]
    assert len(sized) == 1, f"{name}: no placement/golf_size stage"
    assert pl.stages["refine"].inputs["poses"][0] == sized[0]
    assert pl.stages["appearance"].inputs["poses"][0] == sized[0]
    # the size is measured on the hypotheses the linker linked (their indices are the track's)
    assert pl.stages[sized[0]].inputs["hypotheses"][0] == pl.stages["link"].inputs["hypotheses"][0]
