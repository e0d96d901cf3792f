"""Golf through ``source/video``: the golfer is fitted to ``fit_person_px``, never kept by walking's range.

``benchmarks/stress.py --activity golf`` and the issue's filer run ``pipelines/golf.yaml --swap
scene=source/video --set scene.bundle=DIR``. Since e9cc759 ``source/video`` leaves a person whose box
lies within ``keep_px`` (61–113 px: walking's templates) unresized; golf's templates are sized by the
scene's camera (``keypose_flow/detect/bank_camera.py``) and its pixel-unit settings were measured with the
golfer fitted to 72 px — kept at 96 px, stress swing g01 went from 78 to 371 mm (heading flipped). The
pipeline's ``activity: golf`` must reach ``source/video`` through ``--swap`` and turn the range off.
"""
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.runner import prepare, run_pipeline
from keypose_flow.scenes.synth import SynthConfig, synthesize

ROOT = Path(__file__).resolve().parents[2]


def _scene_params(pipeline: str, swap: bool, tmp_path):
    p = prepare(str(ROOT / "pipelines" / pipeline), swaps=["scene=source/video"] if swap else None,
                sets=["scene.bundle=some/bundle"] if swap else None, cache_dir=tmp_path / "cache")
    return p.pipeline.stages["scene"].params


def test_swap_carries_golf_yaml_activity_to_source_video(tmp_path):
    from plugins.source.video import keep_range
    params = _scene_params("golf.yaml", True, tmp_path)
    assert params.activity == "golf"
    assert keep_range(params) is None, "golf must not be kept by walking's keep_px range"
    walking = _scene_params("walking.yaml", True, tmp_path)
    from plugins.source.video import Params
    default = tuple(float(x) for x in Params().keep_px)
    assert walking.activity == "walking" and keep_range(walking) == default and default[1] > default[0]


def test_golf_video_yaml_has_the_golf_policy(tmp_path):
    from plugins.source.video import keep_range
    params = _scene_params("golf_video.yaml", False, tmp_path)
    assert params.activity == "golf" and keep_range(params) is None
    assert params.fit_person_px > 0


def test_keep_range_checks_its_value():
    from plugins.source.video import Params, keep_range
    assert keep_range(Params(activity="walking", keep_px=[])) is None
    assert keep_range(Params(activity="golf", keep_px=[61.0, 113.0])) is None
    with pytest.raises(ValueError, match="keep_px"):
        keep_range(Params(activity="walking", keep_px=[61.0]))


@pytest.fixture(scope="module")
def golf_bundle(tmp_path_factory):
    """A 24-frame synthetic swing, golfer 82 px tall (HOG box ~97 px)."""
    folder = tmp_path_factory.mktemp("golfsrc") / "swing"
    scene = synthesize(SynthConfig(activity="golf", driver="model", n_frames=24, person_px=82.0, seed=2,
                                   n_distractors=0, name="swing"))
    scene.write(folder)
    return folder


@pytest.mark.slow  # a synthetic swing and the person tracker (~12 s idle)
def test_golf_bundle_is_fitted_to_fit_person_px(golf_bundle, tmp_path):
    res = run_pipeline(str(ROOT / "pipelines/golf.yaml"), swaps=["scene=source/video"],
                       sets=[f"scene.bundle={golf_bundle}", "scene.groundtruth=false",
                             "scene.keep_px=[61, 113]"], until="scene",   # a keep range the golfer lies in
                       cache_dir=tmp_path / "cache")
    assert res.ok
    scene = res.artefact("scene")
    boxes = np.asarray(scene["persons"]["boxes"], float)
    h = float(np.nanmedian(boxes[:, 3] - boxes[:, 1]))
    assert 61.0 < h < 113.0 and abs(72.0 / h - 1) > 0.05, f"the test needs a box inside keep_px, off 72: {h:.0f} px"
    s = float(scene["scale"])
    # a keep range would leave her as she is (scale 1); golf's policy fits her box to 72 px
    assert s == pytest.approx(72.0 / h, rel=0.02), (s, h)
