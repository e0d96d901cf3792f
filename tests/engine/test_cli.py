"""The CLI in-process (``keypose_flow.cli.main``): run, status, explain, dag, plugins, show, cache, commands."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest
import yaml

from keypose_flow import cli

TOY_PKG = Path(__file__).resolve().parent / "toys" / "kf_toys"
STAGES = {
    "src": {"uses": "toy/source", "params": {"n": 2}},
    "scale": {"uses": "toy/scale", "inputs": {"x": "src"}, "params": {"gain": 3.0}},
    "diag": {"uses": "toy/diag", "inputs": {"x": "scale"}},
    "evaluate": {"uses": "toy/evaluate", "inputs": {"x": "diag"}},
}


@pytest.fixture
def env(tmp_path, monkeypatch, toys):
    monkeypatch.setenv("KEYPOSE_FLOW_ENTRY_POINTS", "0")
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump({"name": "clitest", "plugin_paths": [str(TOY_PKG)], "stages": STAGES}))
    cache = tmp_path / "cache"

    def run(*args):
        return cli.main([str(a) for a in args])

    return p, cache, run


def test_run_prints_one_line_per_stage_and_a_diagnostics_summary(env, capsys):
    p, cache, run = env
    assert run("run", p, "--cache", cache) == 0
    out = capsys.readouterr().out
    for sid, st in STAGES.items():
        assert any(line.split()[:3] == [sid, st["uses"], "ran"] and line.rstrip().endswith(" s")
                   for line in out.splitlines()), out
    assert "diagnostics (1):" in out and "diag: few_values: only 2 values" in out
    assert run("run", p, "--cache", cache) == 0
    out = capsys.readouterr().out
    assert "4 stages: 4 hit" in out and "(cached)" in out


def test_run_failure_exit_1_with_resume_command(env, capsys, tmp_path):
    p, cache, run = env
    doc = yaml.safe_load(p.read_text())
    doc["stages"]["boom"] = {"uses": "toy/fail", "inputs": {"x": "scale"}}
    p.write_text(yaml.safe_dump(doc))
    assert run("run", p, "--cache", cache, "--set", "scale.gain=2", "--manifest", tmp_path / "m.json") == 1
    err = capsys.readouterr().err
    assert "stage 'boom' (toy/fail) failed: ValueError: toy failure" in err
    assert f"keypose-flow run {p} --from boom --set scale.gain=2 --cache {cache.resolve()}" in err
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["stages"]["boom"]["status"] == "failed"


def test_dry_run_and_status_explain_what_and_why(env, capsys):
    p, cache, run = env
    run("run", p, "--cache", cache)
    capsys.readouterr()
    assert run("run", p, "--cache", cache, "--dry-run", "--set", "scale.gain=5") == 0
    out = capsys.readouterr().out
    assert "hit  src" in out and "RUN  scale" in out and "parameter gain: 3.0 -> 5.0" in out
    assert "3 of 4 stages would run" in out
    assert run("status", p, "--cache", cache, "--set", "scale.gain=5") == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.splitlines()[3:]}
    assert "cached" in lines["src"] and "stale" in lines["scale"] and "gain: 3.0 -> 5.0" in lines["scale"]
    assert run("status", p, "--cache", cache / "other") == 0
    assert "never run" in capsys.readouterr().out


def test_explain_names_parameter_code_and_upstream_changes(env, capsys, toys):
    p, cache, run = env
    run("run", p, "--cache", cache)
    capsys.readouterr()
    assert run("explain", p, "scale", "--cache", cache, "--set", "scale.gain=4", "--set", "src.n=3") == 0
    out = capsys.readouterr().out
    assert "not cached" in out and "parameter gain: 3.0 -> 4.0" in out
    assert "input x (from src.data): upstream digest" in out and "unknown (src is not cached)" in out
    assert run("explain", p, "evaluate", "--cache", cache) == 0
    assert "no differences" in capsys.readouterr().out
    assert run("explain", p, "nope", "--cache", cache) == 2


def test_dag_text_and_dot(env, capsys):
    p, cache, run = env
    assert run("dag", p) == 0
    out = capsys.readouterr().out
    assert "clitest" in out and "x <- src" in out
    assert run("dag", p, "--dot") == 0
    dot = capsys.readouterr().out
    assert dot.startswith('digraph "clitest"') and '"src" -> "scale" [label="x"];' in dot


def test_plugins_lists_parameters_with_defaults_and_docs(env, capsys):
    p, cache, run = env
    assert run("plugins", "toy/scale", "--plugin-path", TOY_PKG) == 0
    out = capsys.readouterr().out
    assert "scale  (v1, kf_toys.stages)" in out and "gain: float = 2.0  -- multiplier" in out
    assert "in  x: artefact with 'values'" in out
    assert run("plugins", "--plugin-path", TOY_PKG) == 0
    out = capsys.readouterr().out
    assert "mode: 'ones' | 'arange' = 'ones'" in out and "tags: list[str] = []" in out


def test_show_pipeline_stage_file_and_key(env, capsys):
    p, cache, run = env
    run("run", p, "--cache", cache)
    capsys.readouterr()
    assert run("show", p, "evaluate", "--cache", cache) == 0
    out = capsys.readouterr().out
    assert "metrics/" in out and "@mean = 3.0" in out and "@kf:plugin = 'toy/evaluate'" in out
    h5 = next(cache.glob("toy__scale/*/*/y.h5"))
    assert run("show", h5) == 0
    assert "values  (2,) float64" in capsys.readouterr().out
    key = h5.parent.name
    assert run("show", key[:10], "--cache", cache) == 0
    assert "values  (2,) float64" in capsys.readouterr().out
    assert run("show", "zzzz", "--cache", cache) == 2


def test_cache_ls_verify_gc(env, capsys):
    p, cache, run = env
    run("run", p, "--cache", cache)
    run("run", p, "--cache", cache, "--set", "scale.gain=7")  # the newest run: keeps its keys
    capsys.readouterr()
    assert run("cache", "ls", "--cache", cache) == 0
    out = capsys.readouterr().out
    assert "7 entries" in out and "toy/scale" in out
    assert run("cache", "verify", "--cache", cache) == 0
    assert "7 intact, 0 bad" in capsys.readouterr().out
    # corrupt one entry: verify reports and quarantines it
    victim = next(cache.glob("toy__source/*/*/data.h5"))  # shared by both runs
    victim.write_bytes(b"garbage")
    assert run("cache", "verify", "--cache", cache) == 1
    assert "1 bad" in capsys.readouterr().out and not victim.exists()
    # gc: entries of the kept (latest) run survive any limit; older ones go, LRU first
    assert run("cache", "gc", "--cache", cache, "--max-size", "0") == 0
    out = capsys.readouterr().out
    assert "deleted 3 entries" in out and "1 old run manifests, 1 quarantined entries" in out, out
    left = {d.parent.parent.parent.name for d in cache.glob("*__*/*/*/manifest.json")}
    assert left == {"toy__scale", "toy__diag", "toy__evaluate"}
    assert run("run", p, "--cache", cache, "--set", "scale.gain=7") == 0
    out = capsys.readouterr().out
    assert "4 stages: 3 hit, 1 ran" in out, out  # the source is recomputed, same digest
    assert run("cache", "gc", "--cache", cache) == 2  # no limit given
    assert run("cache", "gc", "--cache", cache, "--older-than", "soon") == 2


def test_gc_older_than_uses_last_use(env, capsys):
    p, cache, run = env
    run("run", p, "--cache", cache)
    run("run", p, "--cache", cache, "--set", "scale.gain=7")
    for m in cache.glob("*__*/*/*/manifest.json"):
        os.utime(m, (time.time() - 7200, time.time() - 7200))
    capsys.readouterr()
    assert run("cache", "gc", "--cache", cache, "--older-than", "1h", "--dry-run") == 0
    assert "would delete 3 entries" in capsys.readouterr().out  # scale, diag, evaluate of the first run
    assert len(list(cache.glob("*__*/*/*/manifest.json"))) == 7


def test_invalid_pipeline_exit_2(env, capsys, tmp_path):
    p, cache, run = env
    assert run("run", tmp_path / "missing.yaml") == 2
    assert "cannot read the pipeline file" in capsys.readouterr().err
    assert run("run", p, "--cache", cache, "--from", "nope") == 2
    assert "--from: no stage 'nope'" in capsys.readouterr().err


def test_extra_command_modules_are_discovered_and_broken_ones_skipped(tmp_path, monkeypatch, capsys):
    from keypose_flow import commands
    (tmp_path / "kfcmd_good.py").write_text(
        "def register(sub):\n"
        "    p = sub.add_parser('hello-test', help='say hello')\n"
        "    p.set_defaults(func=lambda args: print('hello from a command') or 0)\n")
    (tmp_path / "kfcmd_broken.py").write_text("raise ImportError('missing dependency xyz')\n")
    monkeypatch.setattr(commands, "__path__", [str(tmp_path)])
    monkeypatch.setattr(commands, "__name__", "kfcmd_pkg")
    monkeypatch.syspath_prepend(str(tmp_path.parent))
    pkg = tmp_path.parent / "kfcmd_pkg"
    pkg.mkdir(exist_ok=True)
    for f in ("kfcmd_good.py", "kfcmd_broken.py"):
        (pkg / f).write_text((tmp_path / f).read_text())
    (pkg / "__init__.py").write_text("")
    monkeypatch.setattr(commands, "__path__", [str(pkg)])
    assert cli.main(["hello-test"]) == 0
    cap = capsys.readouterr()
    assert "hello from a command" in cap.out
    assert "command module kfcmd_pkg.kfcmd_broken is broken and was skipped" in cap.err
