"""Background builders against the synthetic scenes' ground-truth backgrounds (issue 7, Must show)."""
import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow.refine.oracle import registration_from_groundtruth
from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
from keypose_flow_plugins.background.none import NoBackground
from keypose_flow_plugins.background.static_median import StaticMedianBackground


def grey_error(est, scene):
    g = lambda x: x.astype(float) @ np.array([0.114, 0.587, 0.299])
    gt = scene["groundtruth"]
    keep = ~gt["person_mask"]
    return float(np.abs(g(est) - g(gt["background"]))[keep].mean())


def test_static_median_against_groundtruth(golf_scene):
    S = StaticMedianBackground
    out = S().run({"scene": golf_scene}, S.Params(), Context("bg"))["background"]
    assert out["enabled"] and out["frames"].shape == golf_scene["frames"].shape
    err = grey_error(out["frames"], golf_scene)
    assert err < 6.0, err
    no_gain = S().run({"scene": golf_scene}, S.Params(gain=False), Context("bg"))["background"]
    assert err <= grey_error(no_gain["frames"], golf_scene)


@pytest.mark.slow  # ~6 s
def test_mosaic_against_groundtruth(walking_scene):
    S = HomographyMosaicBackground
    reg = registration_from_groundtruth(walking_scene["groundtruth"], static=False)
    out = S().run({"scene": walking_scene, "registration": reg}, S.Params(), Context("bg"))["background"]
    err = grey_error(out["frames"], walking_scene)
    assert err < 12.0, err
    # a static median of a moving camera is much worse
    st = StaticMedianBackground().run({"scene": walking_scene}, StaticMedianBackground.Params(),
                                      Context("bg"))["background"]
    assert grey_error(st["frames"], walking_scene) > err + 5


def test_none_is_disabled(golf_scene):
    out = NoBackground().run({"scene": golf_scene}, NoBackground.Params(), Context("bg"))["background"]
    assert out["enabled"] is False and out["frames"].shape == (0,)
