"""The shipped walking pipeline (every real stage: synthetic scene, templates, chamfer detection,
homography chain, Viterbi linking, initialisation, mosaic background, appearance, refinement,
evaluation and every export; Nelder–Mead refinement by default) end to end on a short scene, through the engine, then rerun from the cache.
Needs no ../shared (the shipped motion model drives the scene)."""
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.runner import run_pipeline

pytestmark = pytest.mark.slow  # ~20 s: every real stage of walking.yaml

ROOT = Path(__file__).resolve().parents[2]
SHORT = {"scene.n_frames": 70, "refine.maxfev": 60}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("walking")
    out = tmp / "out"
    sets = dict(SHORT)
    sets["out.path"] = str(out)  # export/folder: one parameter moves every export
    res = run_pipeline(str(ROOT / "pipelines/walking.yaml"), sets=sets, cache_dir=tmp / "cache")
    return res, sets, tmp, out


def test_walking_pipeline_runs_and_exports(run):
    res, sets, tmp, out = run
    assert res.ok, f"{res.failed}: {res.records[res.failed].error}" if res.failed else ""
    m = res.artefact("evaluate")["metrics"]
    assert m["n_frames"] == 70 and m["n_frames_evaluated"] > 0
    assert np.isfinite(m["mpjpe_mm"]) and np.isfinite(m["mpjpe_rel_mm"])
    # a loose sanity bound: pelvis-relative errors of a walking pose stay under 30 cm per joint
    assert m["mpjpe_rel_mm"] < 300
    for f in ("overlay.mp4", "contact_sheet.png", "trajectory.png", "sideview.mp4", "sideview.png",
              "poses.csv", "poses.json", "poses.bvh", "poses.bvh.json"):
        assert (out / f).is_file() and (out / f).stat().st_size > 100, f


def test_walking_pipeline_rerun_is_all_hits(run):
    res, sets, tmp, out = run
    again = run_pipeline(str(ROOT / "pipelines/walking.yaml"), sets=sets, cache_dir=tmp / "cache")
    assert all(r.status == "hit" for r in again.records.values())  # speed: benchmarks/engine.py, docs/results.md
