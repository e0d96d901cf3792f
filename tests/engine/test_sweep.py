"""Sweeps: variants and grids over a base pipeline; shared keys computed once; table and CSV."""
from __future__ import annotations

import csv
import importlib.util
from collections import Counter
from pathlib import Path

import pytest
import yaml

from keypose_flow import cli
from keypose_flow.engine.errors import PipelineError
from keypose_flow.engine.sweep import SweepError, load_experiment, markdown_table, run_sweep

TOY_PKG = Path(__file__).resolve().parent / "toys" / "kf_toys"


@pytest.fixture
def experiment(tmp_path, monkeypatch, toys):
    monkeypatch.setenv("KEYPOSE_FLOW_ENTRY_POINTS", "0")
    base = tmp_path / "base.yaml"
    base.write_text(yaml.safe_dump({"name": "base", "plugin_paths": [str(TOY_PKG)], "stages": {
        "src": {"uses": "toy/source", "params": {"n": 4, "mode": "arange"}},
        "scale": {"uses": "toy/scale", "inputs": {"x": "src"}, "params": {"gain": 1.0}},
        "evaluate": {"uses": "toy/evaluate", "inputs": {"x": "scale"}}}}))
    exp = tmp_path / "exp.yaml"
    exp.write_text(yaml.safe_dump({
        "name": "toyablation", "base": "base.yaml", "cache": "cache",
        "variants": {"full": {}, "negated": {"swap": {"scale": "toy/negate"}},
                     "bigger": {"set": {"src": {"value": 2.0}}}},
        "grid": {"scale.gain": [1.0, 3.0]},
        "metrics": {"stage": "evaluate", "keys": ["metrics/mean", "metrics/max", "metrics/nope"]}},
        sort_keys=False))
    return exp


def test_variants_times_grid_share_their_common_stages(experiment, toys, monkeypatch):
    log = experiment.parent / "calls.log"
    monkeypatch.setenv("TOY_CALL_LOG", str(log))
    exp = load_experiment(experiment)
    assert [v.name for v in exp.variants] == ["full[scale.gain=1.0]", "full[scale.gain=3.0]",
                                              "negated[scale.gain=1.0]", "negated[scale.gain=3.0]",
                                              "bigger[scale.gain=1.0]", "bigger[scale.gain=3.0]"]
    res = run_sweep(exp, jobs=1, backend="sequential")
    rows = {r["variant"]: r for r in res.rows}
    assert rows["full[scale.gain=3.0]"]["metrics/mean"] == pytest.approx(4.5)
    assert rows["negated[scale.gain=1.0]"]["metrics/max"] == 0.0
    assert rows["bigger[scale.gain=1.0]"]["metrics/mean"] == pytest.approx(3.0)
    assert rows["full[scale.gain=1.0]"]["metrics/nope"] == "missing metrics/nope"
    n = Counter(line.split()[0] for line in log.read_text().splitlines())
    # src computed twice (value 1 and 2), not six times; toy/negate ignores gain: one key for both
    assert n["src"] == 2
    assert n["scale"] == 5 and n["evaluate"] == 5
    assert res.setting_columns[:1] == ["scale.gain"] and "scale" in res.setting_columns
    table = markdown_table(res)
    assert table[0].startswith("| variant | scale.gain |") and len(table) == 8


def test_threads_in_parallel_compute_shared_keys_once(experiment, monkeypatch):
    log = experiment.parent / "calls.log"
    monkeypatch.setenv("TOY_CALL_LOG", str(log))
    res = run_sweep(load_experiment(experiment), jobs=3, backend="threading")
    assert all(r["status"] == "ok" for r in res.rows)
    n = Counter(line.split()[0] for line in log.read_text().splitlines())
    assert n["src"] == 2 and n["scale"] == 5


def test_cli_sweep_prints_markdown_and_writes_csv(experiment, capsys):
    out_csv = experiment.parent / "table.csv"
    assert cli.main(["sweep", str(experiment), "--csv", str(out_csv), "--backend", "sequential"]) == 0
    out = capsys.readouterr().out
    assert "| variant | scale.gain | scale | src.value | metrics/mean |" in out
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and rows[1]["variant"] == "full[scale.gain=3.0]" and float(rows[1]["metrics/mean"]) == 4.5
    # everything is cached now: a second sweep computes nothing
    assert cli.main(["sweep", str(experiment), "--csv", str(out_csv), "--backend", "sequential"]) == 0
    assert "0 ran" in capsys.readouterr().out


@pytest.mark.skipif(importlib.util.find_spec("dask") is not None, reason="dask is installed here")
def test_missing_backend_is_a_clear_error(experiment, capsys):
    with pytest.raises(SweepError, match="pip install"):
        run_sweep(load_experiment(experiment), backend="dask")
    assert cli.main(["sweep", str(experiment), "--backend", "ray"]) == 2 or \
        importlib.util.find_spec("ray") is not None
    with pytest.raises(SweepError, match="unknown --backend"):
        run_sweep(load_experiment(experiment), backend="spark")


def test_invalid_variants_fail_before_anything_runs(experiment, toys):
    doc = yaml.safe_load(experiment.read_text())
    doc["variants"]["typo"] = {"set": {"scale.gian": 2}}
    experiment.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(PipelineError, match=r"variant typo(.|\n)*did you mean 'gain'"):
        run_sweep(load_experiment(experiment), backend="sequential")
    assert not toys.CALLS
    doc["base"] = "nope.yaml"
    experiment.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(PipelineError, match="base pipeline 'nope.yaml' not found"):
        load_experiment(experiment)


def test_loky_processes_run_variants_and_share_the_cache(experiment, monkeypatch):
    log = experiment.parent / "calls.log"
    monkeypatch.setenv("TOY_CALL_LOG", str(log))
    # loky reuses its worker processes: workers an earlier test started (the detector's frame chunks)
    # were spawned before TOY_CALL_LOG was set and would not log; start from fresh workers
    from joblib.externals.loky import get_reusable_executor
    get_reusable_executor().shutdown(wait=True)
    res = run_sweep(load_experiment(experiment), jobs=2, backend="loky")
    assert [r["status"] for r in res.rows] == ["ok"] * 6
    n = Counter(line.split()[0] for line in log.read_text().splitlines())
    assert n["src"] == 2 and n["scale"] == 5 and n["evaluate"] == 5
    assert len({line.split()[1] for line in log.read_text().splitlines()}) >= 1


def test_dask_backend_uses_the_scheduler_given_and_closes_its_client(tmp_path, caplog):
    distributed = pytest.importorskip("distributed")
    import logging

    from keypose_flow.engine.sweep import backend_context

    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                       dashboard_address=None)
    try:
        from joblib import Parallel, delayed
        with caplog.at_level(logging.INFO):
            with backend_context("dask", cluster.scheduler_address, verbose=0):
                client = distributed.get_client()
                assert client.scheduler.address == cluster.scheduler_address
                assert Parallel(n_jobs=2)(delayed(abs)(-i) for i in range(3)) == [0, 1, 2]
        assert client.status in ("closed", "closing")
        assert logging.getLogger("distributed").level == logging.WARNING
    finally:
        cluster.close()


def test_scheduler_without_dask_backend_is_refused():
    from keypose_flow.engine.sweep import SweepError, backend_context
    with pytest.raises(SweepError, match="needs --backend dask"):
        with backend_context("loky", "tcp://127.0.0.1:1"):
            pass
    with pytest.raises(SweepError, match="unknown --backend"):
        with backend_context("nope"):
            pass
