"""Fixtures for the engine tests: toy stages loaded through ``plugin_paths``, pipelines in tmp dirs."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

TOYS = Path(__file__).resolve().parent / "toys"
TOY_PKG = TOYS / "kf_toys"
BAD_YAML = Path(__file__).resolve().parent / "bad_yaml"


def write_pipeline(path: Path, stages: dict, **top) -> Path:
    """Write a pipeline YAML using the toy stages."""
    doc = {"plugin_paths": [str(TOY_PKG)], **top, "stages": stages}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.fixture
def toys():
    """The toy stage module, with its call counter reset."""
    if str(TOYS) not in sys.path:
        sys.path.insert(0, str(TOYS))
    from kf_toys import stages
    stages.CALLS.clear()
    return stages


@pytest.fixture
def run(tmp_path, toys):
    """``run(pipeline_path_or_stages, **kw)`` -> RunResult, with an isolated registry and cache."""
    from keypose_flow.engine.registry import Registry
    from keypose_flow.engine.runner import run_pipeline

    cache = tmp_path / "cache"

    def _run(pipeline, **kw):
        if isinstance(pipeline, dict):
            pipeline = write_pipeline(tmp_path / "p.yaml", pipeline)
        kw.setdefault("cache_dir", cache)
        kw.setdefault("registry", Registry(entry_points=False))
        return run_pipeline(pipeline, **kw)

    _run.cache = cache
    return _run


CHAIN = {
    "src": {"uses": "toy/source", "params": {"n": 4}},
    "scale": {"uses": "toy/scale", "inputs": {"x": "src"}, "params": {"gain": 3.0}},
    "diag": {"uses": "toy/diag", "inputs": {"x": "scale"}},
    "evaluate": {"uses": "toy/evaluate", "inputs": {"x": "diag"}},
    "side": {"uses": "toy/source", "params": {"n": 4, "value": 5.0}},
    "add": {"uses": "toy/add", "inputs": {"a": "src", "b": "side"}},
}


@pytest.fixture
def chain():
    """A small DAG: src -> scale -> diag -> evaluate, and (src, side) -> add."""
    import copy
    return copy.deepcopy(CHAIN)
