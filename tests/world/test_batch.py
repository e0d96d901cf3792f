"""``keypose-flow batch``: one pipeline over scene bundles, a shared cache, one table."""
from __future__ import annotations

import csv
from collections import Counter
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from keypose_flow import cli
from keypose_flow.commands.batch import BatchError, find_bundles, markdown_table, run_batch

TOYS = Path(__file__).resolve().parent / "toys" / "kfw_toys"
STAGES = {
    "scene": {"uses": "source/toy_bundle"},
    "model": {"uses": "toy_model/shared", "params": {"size": 6}},
    "estimate": {"uses": "toy_estimate/apply", "inputs": {"scene": "scene", "model": "model"}},
    "evaluate": {"uses": "evaluate/toy_error", "inputs": {"scene": "scene", "poses": "estimate"}},
    "report": {"uses": "export/toy_report", "inputs": {"evaluation": "evaluate"}},
}


def _bundle(root: Path, name: str, n: int, value: float, gt_error: float | None = None, **extra) -> Path:
    b = root / name
    b.mkdir(parents=True)
    (b / "camera.yaml").write_text(yaml.safe_dump({"n": n, "value": value, **extra}))
    if gt_error is not None:
        with h5py.File(b / "groundtruth.h5", "w") as f:
            f["values"] = np.arange(n) * value + gt_error
    return b


@pytest.fixture
def setup(tmp_path, monkeypatch):
    """4 bundles (3 with ground truth, b1 warns, b3 has none), a pipeline, a call log."""
    monkeypatch.setenv("KEYPOSE_FLOW_ENTRY_POINTS", "0")
    log = tmp_path / "calls.log"
    monkeypatch.setenv("KFW_TOY_LOG", str(log))
    # loky reuses worker processes across the session; workers started by earlier tests (the particle
    # refiner's) carry the environment of their start and would compute without the call log
    from joblib.externals.loky import get_reusable_executor
    get_reusable_executor().shutdown(wait=True)
    scenes = tmp_path / "scenes"
    _bundle(scenes, "b0", 5, 1.0, gt_error=0.001)
    _bundle(scenes, "b1", 6, 2.0, gt_error=0.002, warn=True)
    _bundle(scenes, "b2", 7, 3.0, gt_error=0.003)
    _bundle(scenes, "b3", 8, 4.0)
    (scenes / "not_a_bundle").mkdir()
    pipe = tmp_path / "pipe.yaml"
    pipe.write_text(yaml.safe_dump({"name": "toybatch", "plugin_paths": [str(TOYS)], "stages": STAGES},
                                   sort_keys=False))
    return pipe, scenes, tmp_path / "cache", log


def _calls(log: Path) -> Counter:
    return Counter(line.split()[0] for line in log.read_text().splitlines()) if log.exists() else Counter()


def test_batch_table_shared_cache_and_second_run_all_hits(setup):
    pipe, scenes, cache, log = setup
    assert [b.name for b in find_bundles(scenes)] == ["b0", "b1", "b2", "b3"]
    res = run_batch(pipe, scenes, jobs=2, backend="threading", cache_dir=cache)
    rows = {r["bundle"]: r for r in res.rows}
    assert res.ok and list(rows) == ["b0", "b1", "b2", "b3"] and res.source_stage == "scene"
    for i in range(3):
        assert rows[f"b{i}"]["mae_mm"] == pytest.approx(i + 1.0)           # metrics where ground truth exists
        assert rows[f"b{i}"]["ran"] + rows[f"b{i}"]["hit"] == 5
    assert "mae_mm" not in rows["b3"] and rows["b3"]["ran"] + rows["b3"]["hit"] == 3   # no evaluate, no report
    assert rows["b1"]["warnings"] == 2 and rows["b1"]["codes"] == "few_detections gap_concatenated"
    assert rows["b0"]["warnings"] == 0 and rows["b0"]["codes"] == ""
    n = _calls(log)
    assert n["model"] == 1 and n["scene"] == 4 and n["estimate"] == 4 and n["evaluate"] == 3
    assert sum(r["hit"] for r in res.rows) == 3                           # the model, for 3 of the 4 bundles
    table = markdown_table(res)
    assert table[0] == "| bundle | status | seconds | ran | hit | mae_mm | n | warnings | codes |"
    assert len(table) == 6
    again = run_batch(pipe, scenes, jobs=2, backend="threading", cache_dir=cache)
    assert all(r["ran"] == 0 and r["status"] == "ok" for r in again.rows)
    assert [r["hit"] for r in again.rows] == [5, 5, 5, 3]
    assert _calls(log) == n                                              # nothing recomputed
    assert [r["mae_mm"] for r in again.rows[:3]] == [r["mae_mm"] for r in res.rows[:3]]


def test_cli_batch_failed_bundle_is_reported_and_others_run(setup, capsys):
    pipe, scenes, cache, log = setup
    _bundle(scenes, "b4_broken", 3, 1.0, gt_error=0.0, fail=True)
    out_csv = pipe.parent / "table.csv"
    code = cli.main(["batch", str(pipe), "--scenes", str(scenes), "--cache", str(cache), "--out", str(out_csv),
                     "--jobs", "2"])                                      # loky: processes
    assert code == 1
    cap = capsys.readouterr()
    assert "| b4_broken | failed |" in cap.out and "4 of 5 bundles ok" in cap.out
    assert "bundle b4_broken failed: scene (source/toy_bundle)" in cap.err and "marked 'fail'" in cap.err
    with open(out_csv) as f:
        rows = {r["bundle"]: r for r in csv.DictReader(f)}
    assert rows["b2"]["status"] == "ok" and float(rows["b2"]["mae_mm"]) == pytest.approx(3.0)
    assert rows["b4_broken"]["status"] == "failed" and "marked 'fail'" in rows["b4_broken"]["error"]
    assert _calls(log)["model"] == 1
    # the second run: every healthy bundle is all cache hits
    assert cli.main(["batch", str(pipe), "--scenes", str(scenes), "--cache", str(cache), "--out", str(out_csv),
                     "--backend", "sequential"]) == 1
    with open(out_csv) as f:
        rows = list(csv.DictReader(f))
    assert [r["ran"] for r in rows if r["status"] == "ok"] == ["0"] * 4


def test_batch_errors_name_the_fix(setup, tmp_path, capsys):
    pipe, scenes, cache, _ = setup
    with pytest.raises(BatchError, match="no scene bundle"):
        run_batch(pipe, tmp_path / "scenes" / "not_a_bundle", cache_dir=cache)
    gen = tmp_path / "gen.yaml"
    gen.write_text(yaml.safe_dump({"plugin_paths": [str(TOYS)], "stages": {
        "scene": {"uses": "source/toy_generated"}, "model": {"uses": "toy_model/shared"}}}))
    with pytest.raises(BatchError, match=r"--swap scene=source/video"):
        run_batch(gen, scenes, cache_dir=cache)
    two = tmp_path / "two.yaml"
    two.write_text(yaml.safe_dump({"plugin_paths": [str(TOYS)], "stages": {
        "a": {"uses": "source/toy_bundle"}, "b": {"uses": "source/toy_bundle"}}}))
    with pytest.raises(BatchError, match="--source-stage"):
        run_batch(two, scenes, cache_dir=cache)
    res = run_batch(two, scenes, cache_dir=cache, source_stage="a", backend="sequential",
                    sets=["b.bundle=" + str(scenes / "b0")])
    assert res.ok and len(res.rows) == 4
    assert cli.main(["batch", str(pipe), "--scenes", str(scenes), "--cache", str(cache),
                     "--set", "nope.x=1"]) == 2
    assert "no stage 'nope'" in capsys.readouterr().err
