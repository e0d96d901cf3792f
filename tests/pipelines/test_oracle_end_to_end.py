"""The downstream half of the method (initialiser, background, appearance, refiner, evaluation, exports)
run through the engine on a short synthetic scene, with the detector/linker/registration replaced by the
ground-truth oracle stages of ``tests/pipelines/stages`` (needs no ../shared: the scene is driven by the
shipped model). Proves the stages wire together, the metrics and files come out, and a rerun hits."""
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.runner import run_pipeline
from keypose_flow.export import decode_mp4, decode_png
from keypose_flow.export.images import array_to_bytes

pytestmark = pytest.mark.slow  # ~15 s: the oracle pipeline with every export

STAGES = str(Path(__file__).parent / "stages")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("oracle")
    out = tmp / "out"
    spec = {"name": "oracle_walking", "plugin_paths": [STAGES], "stages": {
        "scene": {"uses": "source/synthetic",
                  "params": {"activity": "walking", "driver": "model", "n_frames": 70, "width": 200,
                             "height": 150, "person_px": 70, "path": "straight", "seed": 3,
                             "n_boxes": 2, "n_walls": 1, "n_distractors": 1}},
        "motion_model": {"uses": "oracle/shipped_model", "params": {"activity": "walking"}},
        "registration": {"uses": "oracle/registration", "inputs": {"scene": "scene"}},
        "link": {"uses": "oracle/track", "inputs": {"scene": "scene", "motion_model": "motion_model"},
                 "params": {"position_noise": 0.05, "heading_noise": 0.1, "alpha_noise": 0.0}},
        "init": {"uses": "initializer/interpolate",
                 "inputs": {"track": "link", "motion_model": "motion_model", "registration": "registration"}},
        "background": {"uses": "background/homography_mosaic",
                       "inputs": {"scene": "scene", "registration": "registration"}, "params": {"k": 3}},
        "appearance": {"uses": "appearance/part_histograms",
                       "inputs": {"scene": "scene", "registration": "registration", "poses": "init",
                                  "track": "link"}},
        "refine": {"uses": "refiner/particle",
                   "inputs": {"scene": "scene", "registration": "registration", "track": "link",
                              "motion_model": "motion_model", "poses": "init", "background": "background",
                              "appearance": "appearance"},
                   "params": {"n_particles": 12, "n_layers": 2}},
        "evaluate": {"uses": "evaluate/groundtruth", "inputs": {"scene": "scene", "poses": "refine",
                                                                 "track": "link"}},
        "overlay": {"uses": "export/overlay", "inputs": {"scene": "scene", "poses": "refine",
                                                          "registration": "registration"},
                    "params": {"out_dir": str(out)}},
        "contact_sheet": {"uses": "export/contact_sheet",
                          "inputs": {"scene": "scene", "poses": "refine", "registration": "registration",
                                     "track": "link"}, "params": {"out_dir": str(out), "frames": "track"}},
        "trajectory": {"uses": "export/trajectory", "inputs": {"poses": "refine", "scene": "scene",
                                                                "track": "link"},
                       "params": {"out_dir": str(out)}},
        "table": {"uses": "export/table", "inputs": {"poses": "refine", "scene": "scene"},
                  "params": {"out_dir": str(out)}},
    }}
    res = run_pipeline(spec, cache_dir=tmp / "cache", base_dir=tmp)
    return spec, res, tmp, out


def test_oracle_pipeline_metrics_and_files(run):
    spec, res, tmp, out = run
    assert res.ok, res.records[res.failed].error if res.failed else ""
    m = res.artefact("evaluate")["metrics"]
    assert m["n_frames_evaluated"] > 10
    for k in ("mpjpe_mm", "mpjpe_rel_mm", "root_dx_cm_mean", "root_dy_cm_std", "heading_deg_mean"):
        assert np.isfinite(m[k]), k
    # a pose recovered from true key poses is within half a metre per joint (a loose sanity bound)
    assert m["mpjpe_mm"] < 500 and m["track_recall"] == 1.0
    v = res.artefact("overlay")
    assert (out / "overlay.mp4").read_bytes() == array_to_bytes(v["bytes"])
    assert decode_mp4(out / "overlay.mp4").shape[0] == 70
    assert decode_png((out / "contact_sheet.png").read_bytes()).ndim == 3
    assert (out / "trajectory.png").stat().st_size > 1000 and (out / "poses.csv").is_file()


def test_oracle_pipeline_rerun_hits_from_cache(run):
    spec, res, tmp, out = run
    again = run_pipeline(spec, cache_dir=tmp / "cache", base_dir=tmp)
    assert again.ok and all(r.status == "hit" for r in again.records.values())  # speed: benchmarks/engine.py


def test_bvh_export_round_trip(run, tmp_path):
    """The exported BVH re-reads (keypose_flow.mocap's reader) to the same joints within 1 mm."""
    from keypose_flow.mocap import forward_kinematics
    from keypose_flow.mocap.bvh import read_bvh_world
    from keypose_flow.motion_model import MotionModel
    from keypose_flow_plugins.export.bvh import BvhExportStage
    from keypose_flow.engine.stage import Context

    spec, res, tmp, out = run
    poses, mm = res.artefact("refine"), res.artefact("motion_model")
    art = BvhExportStage().run({"poses": poses, "scene": res.artefact("scene"), "motion_model": mm},
                               BvhExportStage.Params(out_dir=str(tmp_path)), Context("bvh"))
    path = tmp_path / "poses.bvh"
    assert path.read_bytes() == array_to_bytes(art["bvh"]["bytes"])
    trial = read_bvh_world(path)
    J, _ = forward_kinematics(trial.skeleton, trial.root_pos, trial.rotations)
    valid = np.flatnonzero(poses["valid"])
    ref = np.asarray(poses["joints"])[valid[0]:valid[-1] + 1]
    assert J.shape == ref.shape and np.abs(J - ref).max() < 1e-3
    assert MotionModel.from_artefact(mm).skeleton.n_bones == J.shape[1]
