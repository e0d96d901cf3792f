"""Every shipped pipeline and experiment validates (plugins, ports, parameters) without running, and the
pipeline-local stages behave."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.stage import Context

ROOT = Path(__file__).resolve().parents[2]
PIPELINES = sorted((ROOT / "pipelines").glob("*.yaml")) + sorted((ROOT / "pipelines/experiments").glob("walking_eval_*.yaml"))
EXPERIMENTS = [p for p in sorted((ROOT / "pipelines/experiments").glob("*.yaml")) if not p.stem.startswith("walking_eval")]


@pytest.mark.parametrize("path", PIPELINES, ids=lambda p: p.name)
def test_pipeline_validates(path, tmp_path):
    from keypose_flow.engine.runner import prepare
    prepare(str(path), cache_dir=tmp_path)


@pytest.mark.parametrize("path", EXPERIMENTS, ids=lambda p: p.name)
def test_experiment_variants_validate(path, tmp_path):
    from keypose_flow.engine.runner import prepare
    from keypose_flow.engine.sweep import load_experiment
    exp = load_experiment(path)
    assert exp.metrics_stage == "evaluate" and exp.metrics_keys
    for v in exp.variants:
        prepare(exp.base, sets=v.sets, swaps=v.swaps, cache_dir=tmp_path)


def test_thin_track_keeps_every_other_detection():
    spec = importlib.util.spec_from_file_location("thin_track", ROOT / "pipelines/stages/thin_track.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    K = 5
    tr = {"frame": np.arange(K) * 30, "ground_xy": np.zeros((K, 2)), "heading": np.zeros(K),
          "alpha": np.zeros((K, 3)), "key": np.zeros(K, int), "hypothesis": np.array([1, 4, 6, 8, 9]),
          "rejected": np.zeros(10, bool), "traj_frame": np.arange(K), "traj_xy": np.zeros((K, 2)),
          "traj_heading": np.zeros(K)}
    out = mod.ThinTrack().run({"track": tr}, mod.Params(every=2, offset=1), Context("thin"))["track"]
    assert list(out["frame"]) == [30, 90] and list(out["hypothesis"]) == [4, 8]
    assert list(np.nonzero(out["rejected"])[0]) == [1, 6, 9]
    same = mod.ThinTrack().run({"track": tr}, mod.Params(), Context("thin"))["track"]
    assert all(np.array_equal(same[k], tr[k]) for k in tr)
    with pytest.raises(ValueError, match="offset"):
        mod.ThinTrack().run({"track": tr}, mod.Params(every=2, offset=2), Context("thin"))


@pytest.mark.parametrize("swap", ["refine=refiner/nelder_mead", "link=linker/greedy", "background=background/none",
                                  "background=background/static_median", "registration=registration/static"])
def test_walking_stages_swap(swap, tmp_path):
    """The alternative implementations drop into walking.yaml by --swap (ports and parameters fit)."""
    from keypose_flow.engine.errors import PipelineError
    from keypose_flow.engine.runner import prepare
    try:
        prepare(str(ROOT / "pipelines/walking.yaml"), swaps=[swap], cache_dir=tmp_path)
    except PipelineError as e:
        pytest.fail(f"--swap {swap}: {e}")
