"""Issue 9: a scene with half its key postures hidden produces warnings, not silence.

The default walking scene (shipped motion model, no ../shared; 200 frames), with the person erased
(replaced by the scene's true background) for ±4 frames around every other true key posture. The
linker can bridge a hidden key posture with a look-alike one, but the refiner's image-support check
finds the frames where the recovered body covers only background.
"""
from pathlib import Path

import numpy as np
import pytest
import yaml

from keypose_flow.engine.runner import run_pipeline
from keypose_flow.scenes.synth import SynthConfig, synthesize

pytestmark = pytest.mark.slow  # ~60 s: a full walking pipeline on a scene with erased key postures

ROOT = Path(__file__).resolve().parents[2]
HALF = 4   # frames erased on each side of a hidden key posture


def _hidden_bundle(folder: Path, n_frames: int = 200, half: int = HALF):
    import cv2

    scene = synthesize(SynthConfig(activity="walking", driver="model", n_frames=n_frames, width=320, height=240,
                                   path="circle", radius=5.0, seed=0))
    gt = scene.groundtruth
    hidden = np.asarray(gt["key_frames"])[1::2]
    for k in hidden:
        for t in range(max(k - half, 0), min(k + half + 1, n_frames)):
            m = cv2.dilate(np.asarray(gt["person_mask"][t], np.uint8), np.ones((7, 7), np.uint8)) > 0
            scene.frames[t][m] = np.asarray(gt["background"][t])[m]
    scene.write(folder)
    return hidden


def _pipeline(tmp: Path, bundle: Path) -> Path:
    spec = yaml.safe_load((ROOT / "pipelines/walking.yaml").read_text())
    spec["stages"]["scene"] = {"uses": "source/video", "params": {"bundle": str(bundle)}}
    for sid in [s for s, v in spec["stages"].items() if v["uses"].startswith("export/")]:
        del spec["stages"][sid]
    path = tmp / "hidden.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def hidden_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("hidden")
    hidden = _hidden_bundle(tmp / "bundle")
    res = run_pipeline(str(_pipeline(tmp, tmp / "bundle")), cache_dir=tmp / "cache")
    return res, hidden


def test_hidden_key_postures_produce_a_warning_naming_their_frames(hidden_run):
    res, hidden = hidden_run
    assert res.ok, res.failed
    diags = [d for r in res.records.values() for d in r.diagnostics]
    weak = [d for d in diags if d["code"] == "weak_image_support"]
    assert weak, f"silence: diagnostics were {[d['code'] for d in diags]}"
    runs = weak[0]["details"]["frames"]
    # every hidden key posture's frames (k ± HALF, erased) are reported, and the warning is not a blanket
    # over the video
    for k in hidden:
        assert any(a <= k + HALF and k - HALF <= b for a, b in runs), (k, runs)
    assert sum(b - a + 1 for a, b in runs) <= 50, runs
    support = np.asarray(res.artefact("refine")["image_support"])
    assert support.shape == (200,)
    med = np.nanmedian(support)
    for k in hidden:
        win = support[max(k - HALF, 0):k + HALF + 1]
        assert np.nanmin(win) < 0.55 * med, (k, win, med)
