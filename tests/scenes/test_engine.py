"""The source stages through the engine: the artefacts survive the HDF5 cache, a bad bundle fails
before anything is cached."""
import numpy as np
import pytest
import yaml

from keypose_flow.engine.runner import run_pipeline


def test_synthetic_scene_round_trips_through_the_cache(tmp_path):
    spec = {"name": "scene_only", "stages": {"scene": {"uses": "source/synthetic", "params": {
        "activity": "golf", "driver": "model", "n_frames": 8, "n_distractors": 1, "seed": 4}}}}
    r1 = run_pipeline(spec, cache_dir=tmp_path / "cache", base_dir=tmp_path)
    assert r1.ok
    a = r1.artefact("scene")
    r2 = run_pipeline(spec, cache_dir=tmp_path / "cache", base_dir=tmp_path)
    assert r2.records["scene"].status == "hit"
    b = r2.artefact("scene")
    np.testing.assert_array_equal(a["frames"], b["frames"])
    np.testing.assert_array_equal(a["groundtruth"]["person_mask"], b["groundtruth"]["person_mask"])
    assert list(b["groundtruth"]["key_names"]) == list(a["groundtruth"]["key_names"])
    assert b["groundtruth"]["activity"] == "golf" and b["static_camera"] is True and b["ref_frame"] == 0


def test_bad_camera_yaml_fails_and_caches_nothing(tmp_path):
    b = tmp_path / "bundle"
    b.mkdir()
    (b / "camera.yaml").write_text(yaml.safe_dump({"fps": 25, "video": "missing.mp4", "ground": {
        "points": [{"image": [0, 0], "ground": [0, 0]}, {"image": [1, 0], "ground": [1, 0]},
                   {"image": [2, 0], "ground": [2, 0]}, {"image": [3, 0], "ground": [3, 0]}]}}))
    spec = {"name": "bad", "stages": {"scene": {"uses": "source/video", "params": {"bundle": str(b)}}}}
    r = run_pipeline(spec, cache_dir=tmp_path / "cache", base_dir=tmp_path)
    assert not r.ok and r.failed == "scene"
    assert "degenerate" in r.records["scene"].as_json()["error"]
    assert not list((tmp_path / "cache").rglob("*.h5"))
