"""A batch of bundles through a 2-worker dask ``LocalCluster`` (``pip install -e ".[dask]"``; CI installs
it): the shared stage is computed once across the worker processes (the cache's per-key lock), every
artefact's digest equals a local run's, the client is closed and dask logs at WARNING."""
from __future__ import annotations

import json
import logging
import os
from collections import Counter
from pathlib import Path

import pytest
import yaml

TOYS = Path(__file__).resolve().parent / "toys"
STAGES = {
    "scene": {"uses": "source/kfc_bundle"},
    "model": {"uses": "kfc_model/slow", "params": {"seconds": 1.5}},
    "estimate": {"uses": "kfc_estimate/apply", "inputs": {"scene": "scene", "model": "model"}},
}


@pytest.fixture
def batch_setup(tmp_path, monkeypatch):
    monkeypatch.setenv("KEYPOSE_FLOW_ENTRY_POINTS", "0")
    log = tmp_path / "calls.log"
    monkeypatch.setenv("KF_CLUSTER_LOG", str(log))
    scenes = tmp_path / "scenes"
    for i in range(4):
        (scenes / f"b{i}").mkdir(parents=True)
        (scenes / f"b{i}" / "camera.yaml").write_text(yaml.safe_dump({"n": 5 + i, "value": 1.0 + i}))
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text(yaml.safe_dump({"name": "clusterbatch", "plugin_paths": [str(TOYS)], "stages": STAGES},
                                   sort_keys=False))
    return pipe, scenes, tmp_path, log


def _digests(rows) -> dict[str, dict[str, dict]]:
    out = {}
    for r in rows:
        run = json.loads(Path(r["manifest"]).read_text())
        out[r["bundle"]] = {sid: s["digests"] for sid, s in run["stages"].items()}
    return out


@pytest.mark.slow
def test_two_worker_local_cluster_batch_computes_shared_stages_once(batch_setup):
    distributed = pytest.importorskip("distributed")
    from distributed.client import _get_global_client

    from keypose_flow.commands.batch import run_batch

    pipe, scenes, tmp, log = batch_setup
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=None, silence_logs=logging.WARNING)
    try:
        worker_pids = set(distributed.Client(cluster).run(os.getpid).values())
        _get_global_client().close()
        res = run_batch(pipe, scenes, jobs=2, backend="dask", scheduler=cluster.scheduler_address,
                        cache_dir=tmp / "cache_dask")
    finally:
        cluster.close()
    assert res.ok and [r["bundle"] for r in res.rows] == ["b0", "b1", "b2", "b3"], [r["error"] for r in res.rows]
    calls = [line.split() for line in log.read_text().splitlines()]
    n = Counter(s for s, _ in calls)
    assert n == {"scene": 4, "model": 1, "estimate": 4}, n       # the shared stage once, not once per worker
    pids = {int(p) for _, p in calls}
    assert pids <= worker_pids and len(pids) == 2, (pids, worker_pids)   # both workers computed
    assert sum(r["hit"] for r in res.rows) == 3                   # three bundles found the model cached
    assert _get_global_client() is None                           # the client was closed
    assert logging.getLogger("distributed").level == logging.WARNING

    log.unlink()
    local = run_batch(pipe, scenes, jobs=1, backend="sequential", cache_dir=tmp / "cache_local")
    assert local.ok and Counter(line.split()[0] for line in log.read_text().splitlines())["model"] == 1
    d_dask, d_local = _digests(res.rows), _digests(local.rows)
    assert set(d_dask) == {"b0", "b1", "b2", "b3"} and all(len(v) == 3 for v in d_dask.values())
    assert d_dask == d_local                                      # the same artefacts, bit for bit
