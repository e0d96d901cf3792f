"""A scene without ground truth is the normal case: the run succeeds, evaluation says 'no ground truth',
every export is written, to the one folder that ``out.path`` names."""
from pathlib import Path

import pytest

from keypose_flow.engine.runner import run_pipeline
from keypose_flow.scenes.synth import SynthConfig, synthesize

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    folder = tmp_path_factory.mktemp("nogt") / "my_walk"
    scene = synthesize(SynthConfig(activity="walking", driver="model", n_frames=60, seed=3, name="my_walk"))
    scene.write(folder)
    (folder / "groundtruth.h5").unlink()  # a user's bundle: video and camera.yaml only
    return folder


@pytest.mark.slow  # the whole walking pipeline on a 60-frame bundle (~15 s idle)
def test_walking_pipeline_without_groundtruth_succeeds(bundle, tmp_path):
    out = tmp_path / "results"
    res = run_pipeline(str(ROOT / "pipelines/walking.yaml"),
                       sets=[f"scene.bundle={bundle}", "refine.maxfev=40", f"out.path={out}"],
                       swaps=["scene=source/video"], cache_dir=tmp_path / "cache")
    assert res.ok, f"{res.failed}: {res.records[res.failed].error}" if res.failed else ""
    ev = res.artefact("evaluate")
    assert ev["has_groundtruth"] is False and "metrics" not in ev
    codes = [(sid, d["code"]) for sid, d in res.diagnostics()]
    assert ("evaluate", "no_ground_truth") in codes
    for f in ("overlay.mp4", "contact_sheet.png", "trajectory.png", "sideview.mp4", "poses.csv", "poses.bvh"):
        assert (out / f).is_file() and (out / f).stat().st_size > 100, f
