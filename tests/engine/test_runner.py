"""Runner and cache semantics with toy stages: call counters prove what was (re)computed."""
from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from keypose_flow.engine.errors import PipelineError



def statuses(res):
    return {k: r.status for k, r in res.records.items()}


def test_first_run_computes_everything_second_run_hits(run, chain, toys):
    r1 = run(chain)
    assert r1.ok and set(statuses(r1).values()) == {"ran"}
    assert dict(toys.CALLS) == {s: 1 for s in chain}
    r2 = run(chain)
    assert set(statuses(r2).values()) == {"hit"}
    assert dict(toys.CALLS) == {s: 1 for s in chain}  # nothing recomputed
    np.testing.assert_allclose(r2.artefact("scale")["values"], 3.0 * np.ones(4))
    assert r2.artefact("evaluate")["metrics"] == {"mean": 3.0, "n": 4, "max": 3.0}


def test_parameter_change_recomputes_downstream_only(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    chain["scale"]["params"]["gain"] = 4.0
    r = run(chain)
    assert statuses(r) == {"src": "hit", "side": "hit", "scale": "ran", "diag": "ran", "evaluate": "ran",
                           "add": "hit"}
    assert dict(toys.CALLS) == {"scale": 1, "diag": 1, "evaluate": 1}


def test_set_override_is_yaml_typed_and_recomputes_like_an_edit(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    r = run(chain, sets=["scale.gain=4"])
    assert dict(toys.CALLS) == {"scale": 1, "diag": 1, "evaluate": 1}
    assert r.artefact("evaluate")["metrics"]["mean"] == 4.0
    # the same value written in the YAML gives the same key: a hit
    toys.CALLS.clear()
    chain["scale"]["params"]["gain"] = 4.0
    r2 = run(chain)
    assert not toys.CALLS and r2.records["scale"].key == r.records["scale"].key


def test_from_recomputes_stage_and_everything_downstream(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    r = run(chain, from_="scale")
    assert dict(toys.CALLS) == {"scale": 1, "diag": 1, "evaluate": 1}
    assert statuses(r)["add"] == "hit"


def test_force_recomputes_only_that_stage_when_its_output_is_unchanged(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    r = run(chain, force=["scale"])
    # deterministic output: byte-identical artefact, so downstream keys are unchanged and hit
    assert dict(toys.CALLS) == {"scale": 1}
    assert statuses(r)["diag"] == "hit" and statuses(r)["evaluate"] == "hit"


def test_swap_replaces_the_plugin_and_drops_params_it_lacks(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    r = run(chain, swaps=["scale=toy/negate"])
    assert dict(toys.CALLS) == {"scale": 1, "diag": 1, "evaluate": 1}
    assert r.records["scale"].plugin == "toy/negate"
    assert any("gain" in n for n in r.records["scale"].notes)
    np.testing.assert_allclose(r.artefact("scale")["values"], -np.ones(4))


def test_until_runs_only_the_upstream_closure(run, chain, toys):
    r = run(chain, until="scale")
    assert set(r.records) == {"src", "scale"}
    assert dict(toys.CALLS) == {"src": 1, "scale": 1}


def test_dry_run_runs_nothing_and_says_why(run, chain, toys):
    run(chain)
    toys.CALLS.clear()
    r = run(chain, sets=["scale.gain=7"], dry_run=True)
    assert not toys.CALLS
    assert r.records["src"].status == "cached"
    assert r.records["scale"].status == "would-run" and "gain: 3.0 -> 7.0" in r.records["scale"].reason
    assert "upstream scale will run" in r.records["diag"].reason


def test_unchanged_upstream_output_stops_invalidation(run, toys):
    # src changes its parameter 'label'? no: 'sleep' changes the key but not the artefact
    stages = {"src": {"uses": "toy/source", "params": {"n": 3}},
              "scale": {"uses": "toy/scale", "inputs": {"x": "src"}}}
    run(stages)
    toys.CALLS.clear()
    stages["src"]["params"]["sleep"] = 0.001
    r = run(stages)
    assert dict(toys.CALLS) == {"src": 1}
    assert r.records["scale"].status == "hit"


def test_code_change_in_first_party_helper_invalidates_its_users(tmp_path, toys):
    """A toy package copied under a unique name; editing its helper recomputes the stage that imports it."""
    from keypose_flow.engine.registry import Registry
    from keypose_flow.engine.runner import run_pipeline

    pkg = tmp_path / "kf_toys_codechange"
    shutil.copytree(Path(toys.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    stages = {"src": {"uses": "toy/source"}, "scale": {"uses": "toy/scale", "inputs": {"x": "src"}},
              "const": {"uses": "toy/constant"}}
    p = tmp_path / "p.yaml"
    import yaml
    p.write_text(yaml.safe_dump({"plugin_paths": [str(pkg)], "stages": stages}))
    kw = dict(cache_dir=tmp_path / "cache")
    r1 = run_pipeline(p, registry=Registry(entry_points=False), **kw)
    assert r1.ok
    assert "kf_toys_codechange.helper" in r1.records["scale"].key_inputs["code"]
    assert "kf_toys_codechange.helper" not in r1.records["const"].key_inputs["code"]
    helper = pkg / "helper.py"
    # comment and docstring edits keep the cache
    helper.write_text(helper.read_text().replace('"""Multiply by ``gain``."""', '"""Multiply (edited doc)."""')
                      + "\n# a comment\n")
    r2 = run_pipeline(p, registry=Registry(entry_points=False), **kw)
    assert set(statuses(r2).values()) == {"hit"}
    # a real code change invalidates the stages whose module imports the helper (stages.py), only them
    helper.write_text(helper.read_text().replace("* gain", "* gain + 0.0"))
    # ... but not inside this process, which still runs the imported code: its results must not be
    # stored under the new code's key (a long-lived process would poison the cache)
    r_same = run_pipeline(p, registry=Registry(entry_points=False), **kw)
    assert r_same.records["scale"].key == r2.records["scale"].key
    for m in [m for m in sys.modules if m.startswith("kf_toys_codechange")]:
        del sys.modules[m]  # what a new process sees
    r3 = run_pipeline(p, registry=Registry(entry_points=False), **kw)
    assert r3.records["scale"].key != r2.records["scale"].key and r3.records["scale"].status == "ran"
    assert r3.records["src"].status == "ran"  # toy/source lives in stages.py too (module granularity)
    assert r3.records["const"].status == "hit"
    from keypose_flow.engine.keys import diff_key_inputs
    diffs = diff_key_inputs(r2.records["scale"].key_inputs, r3.records["scale"].key_inputs)
    assert any("kf_toys_codechange.helper" in d for d in diffs)


def test_corrupt_artefact_is_quarantined_and_recomputed(run, chain, toys):
    r1 = run(chain)
    f = Path(r1.records["scale"].entry_dir) / "y.h5"
    data = bytearray(f.read_bytes())
    payload = np.full(4, 3.0).tobytes()  # the stored values: flip bytes inside the dataset itself
    at = bytes(data).index(payload)
    data[at + 3] ^= 0xFF
    f.write_bytes(bytes(data))
    toys.CALLS.clear()
    r2 = run(chain)
    assert r2.ok
    assert dict(toys.CALLS) == {"scale": 1}
    assert r2.records["scale"].status == "ran" and "corrupt" in r2.records["scale"].reason
    assert r2.records["diag"].status == "hit"  # same digest after recomputation
    q = list((run.cache / "quarantine").iterdir())
    assert len(q) == 1 and (q[0] / "QUARANTINED.txt").is_file()


def test_truncated_and_partial_entries_are_repaired(run, chain, toys):
    r1 = run(chain)
    f = Path(r1.records["src"].entry_dir) / "data.h5"
    f.write_bytes(f.read_bytes()[:100])
    (Path(r1.records["side"].entry_dir) / "manifest.json").unlink()  # a partial entry
    toys.CALLS.clear()
    r2 = run(chain)
    assert r2.ok and toys.CALLS["src"] == 1 and toys.CALLS["side"] == 1
    assert statuses(r2)["scale"] == "hit"
    assert len(list((run.cache / "quarantine").iterdir())) == 2


def test_source_files_are_digested_by_content(run, tmp_path, toys):
    data = tmp_path / "numbers.txt"
    data.write_text("1 2 3")
    stages = {"read": {"uses": "toy/reader", "params": {"path": str(data)}}}
    run(stages)
    run(stages)
    assert toys.CALLS["read"] == 1
    data.write_text("1 2 4")
    r = run(stages)
    assert toys.CALLS["read"] == 2
    np.testing.assert_allclose(r.artefact("read")["values"], [1, 2, 4])


def test_failure_reports_stage_plugin_error_and_resume_command(run, chain, toys, tmp_path):
    chain["boom"] = {"uses": "toy/fail", "inputs": {"x": "scale"}, "params": {"message": "kaput"}}
    chain["after"] = {"uses": "toy/evaluate", "inputs": {"x": "boom"}}
    r = run(chain)
    assert not r.ok and r.failed == "boom"
    rec = r.records["boom"]
    assert rec.status == "failed" and rec.plugin == "toy/fail" and "ValueError: kaput" in rec.error
    assert r.records["after"].status == "skipped"
    assert "--from boom" in r.resume_command and "keypose-flow run" in r.resume_command
    man = json.loads(Path(r.manifest_path).read_text())
    assert man["stages"]["boom"]["status"] == "failed" and man["failed"] == "boom"
    # fixing the stage and resuming reuses what was cached
    toys.CALLS.clear()
    r2 = run(chain, sets=["boom.fail=false"], from_="boom")
    assert r2.ok and toys.CALLS["boom"] == 1 and toys.CALLS["after"] == 1
    assert all(toys.CALLS[s] == 0 for s in ("src", "scale", "side"))  # upstream reused from the cache


def test_run_manifest_records_every_stage(run, chain, tmp_path):
    r = run(chain, manifest=tmp_path / "m.json")
    m = json.loads((tmp_path / "m.json").read_text())
    assert set(m["stages"]) == set(chain)
    for sid, s in m["stages"].items():
        assert s["status"] == "ran" and len(s["key"]) == 64 and s["plugin"] == chain[sid]["uses"]
        for path in s["artefacts"].values():
            assert Path(path).is_file()
    assert Path(r.manifest_path).parent.name == "runs"


def test_diagnostics_are_stored_and_reported_from_cache(run, toys):
    stages = {"src": {"uses": "toy/source", "params": {"n": 2}}, "d": {"uses": "toy/diag", "inputs": {"x": "src"}}}
    r1 = run(stages)
    assert [d["code"] for _, d in r1.diagnostics()] == ["few_values"]
    r2 = run(stages)
    assert r2.records["d"].status == "hit"
    assert [(s, d["code"]) for s, d in r2.diagnostics()] == [("d", "few_values")]
    from keypose_flow.engine.h5store import read_provenance
    prov = read_provenance(str(Path(r2.records["d"].entry_dir) / "y.h5"))
    assert json.loads(prov["diagnostics"])[0]["details"] == {"n": 2}
    assert prov["plugin"] == "toy/diag" and prov["key"] == r2.records["d"].key


def test_parallel_jobs_give_the_same_results(run, chain, toys):
    r = run(chain, jobs=2)
    assert r.ok and dict(toys.CALLS) == {s: 1 for s in chain}
    assert r.artefact("add")["values"].tolist() == [6.0] * 4


def test_multiple_outputs_and_optional_inputs(run, toys):
    stages = {"src": {"uses": "toy/source", "params": {"mode": "arange", "n": 4, "value": 0.5}},
              "split": {"uses": "toy/split", "inputs": {"x": "src"}, "params": {"threshold": 0.75}},
              "add": {"uses": "toy/add", "inputs": {"a": "split.low", "b": "split.low"}},
              "add3": {"uses": "toy/add", "inputs": {"a": "split.high", "b": "split.high", "c": "split.high"}}}
    r = run(stages)
    assert r.artefact("add")["values"].tolist() == [0.0, 1.0]
    assert r.artefact("add3")["values"].tolist() == [3.0, 4.5]
    with pytest.raises(ValueError, match="name one"):
        r.artefact("split")


def test_inputs_are_read_only(run, toys):
    from dataclasses import dataclass
    from keypose_flow.engine.stage import Stage, param
    from keypose_flow.engine.registry import Registry

    @dataclass
    class P:
        k: int = param(0, "unused")

    class Mutator(Stage):
        kind, name, version = "toy", "mutator", "1"
        Params = P
        inputs = {"x": "values"}
        outputs = {"y": "values"}

        def run(self, inputs, params, ctx):
            inputs["x"]["values"][0] = 99.0
            return {"y": {}}

    reg = Registry(entry_points=False)
    reg.register(Mutator)
    r = run({"src": {"uses": "toy/source"}, "m": {"uses": "toy/mutator", "inputs": {"x": "src"}}}, registry=reg)
    assert not r.ok and "read-only" in r.records["m"].error


def test_bad_override_is_a_pipeline_error(run, chain):
    with pytest.raises(PipelineError, match="did you mean 'gain'"):
        run(chain, sets=["scale.gian=2"])
    with pytest.raises(PipelineError, match="no stage 'scal'"):
        run(chain, sets=["scal.gain=2"])
    with pytest.raises(PipelineError, match="expected a number"):
        run(chain, sets=["scale.gain=fast"])
    with pytest.raises(PipelineError, match="unknown plugin 'toy/negat'"):
        run(chain, swaps=["scale=toy/negat"])
    with pytest.raises(PipelineError, match="--from"):
        run(chain, from_="nope")


def _corrupt_keeping_stat(f: Path) -> None:
    st = f.stat()
    data = bytearray(f.read_bytes())
    at = bytes(data).index(np.ones(4).tobytes())
    data[at + 6] ^= 0x01
    with open(f, "r+b") as fh:  # in place: same inode
        fh.write(bytes(data))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))


def test_corruption_invisible_to_stat_is_found_by_cache_verify(run, chain, toys):
    """By default a load trusts an unchanged (size, mtime, inode); `cache verify` re-hashes everything."""
    from keypose_flow.engine.maintenance import verify_all
    r1 = run(chain)
    _corrupt_keeping_stat(Path(r1.records["src"].entry_dir) / "data.h5")
    n, bad = verify_all(r1.cache)
    assert len(bad) == 1 and "content digest" in bad[0][1]
    toys.CALLS.clear()
    r2 = run(chain, sets=["scale.gain=5"])
    assert r2.ok and toys.CALLS["src"] == 1  # quarantined by verify: recomputed
    np.testing.assert_allclose(r2.artefact("scale")["values"], 5.0)


def test_loads_skip_the_digest_only_for_an_unchanged_stamp(run, chain, toys, monkeypatch):
    from keypose_flow.engine import cache as cache_mod
    r1 = run(chain)
    calls = []
    real = cache_mod.digest_artefact
    monkeypatch.setattr(cache_mod, "digest_artefact", lambda a: calls.append(1) or real(a))
    r2 = run(chain, sets=["scale.gain=5"])  # scale loads src: trusted stamp, no digest
    assert r2.ok and not calls
    f = Path(r1.records["src"].entry_dir) / "data.h5"
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 1000))  # touched: re-verified on lookup
    r3 = run(chain, sets=["scale.gain=6"])
    assert r3.ok and calls


def test_corruption_invisible_to_stat_is_caught_when_loading_and_repaired(run, chain, toys, monkeypatch):
    """With KEYPOSE_FLOW_VERIFY_LOADS=1 every load re-hashes: the content digest on load catches it."""
    monkeypatch.setenv("KEYPOSE_FLOW_VERIFY_LOADS", "1")
    r1 = run(chain)
    f = Path(r1.records["src"].entry_dir) / "data.h5"
    st = f.stat()
    data = bytearray(f.read_bytes())
    at = bytes(data).index(np.ones(4).tobytes())
    data[at + 6] ^= 0x01
    with open(f, "r+b") as fh:  # in place: same inode
        fh.write(bytes(data))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    toys.CALLS.clear()
    r2 = run(chain, sets=["scale.gain=5"])  # scale must load src
    assert r2.ok
    assert toys.CALLS["src"] == 1 and toys.CALLS["scale"] == 1
    np.testing.assert_allclose(r2.artefact("scale")["values"], 5.0)
    assert len(list((run.cache / "quarantine").iterdir())) == 1


def test_status_survives_a_failing_source_files(run, toys, tmp_path):
    from dataclasses import dataclass
    from keypose_flow.engine.registry import Registry
    from keypose_flow.engine.runner import Runner, prepare
    from keypose_flow.engine.stage import Stage, param

    @dataclass
    class P:
        k: int = param(0, "unused")

    class BadSources(Stage):
        kind, name, version = "toy", "badsources", "1"
        Params = P
        outputs = {"y": "nothing"}

        def source_files(self, params):
            raise OSError("cannot list the folder")

        def run(self, inputs, params, ctx):
            return {"y": {}}

    reg = Registry(entry_points=False)
    reg.register(BadSources)
    stages = {"b": {"uses": "toy/badsources"}}
    r = run(stages, registry=reg)
    assert not r.ok and "cannot list the folder" in r.records["b"].error
    prep = prepare({"stages": stages}, cache_dir=tmp_path / "c", registry=reg)
    recs = Runner(prep).plan()
    assert recs["b"].status == "would-run" and "cannot list the folder" in recs["b"].reason


def test_hits_report_the_seconds_the_stage_took_when_computed(run, toys):
    stages = {"src": {"uses": "toy/source", "params": {"sleep": 0.2}}}
    r1 = run(stages)
    r2 = run(stages)
    assert r1.records["src"].compute_seconds >= 0.2 and r2.records["src"].status == "hit"
    assert r2.records["src"].compute_seconds == pytest.approx(r1.records["src"].compute_seconds)
    assert r2.records["src"].seconds < r2.records["src"].compute_seconds  # the hit's own time, not the stored one
    assert r2.as_json()["stages"]["src"]["compute_seconds"] >= 0.2


def test_jobs_start_a_stage_as_soon_as_its_own_inputs_are_ready(run, toys, tmp_path):
    """fast -> after_fast must not wait for the slow, independent branch (no waves): 'slow' cannot finish
    before after_fast has created its file, so a runner in waves fails here with a timeout."""
    done = tmp_path / "after_fast.done"
    stages = {"slow": {"uses": "toy/gate", "params": {"wait_for": str(done), "timeout": 60.0}},
              "fast": {"uses": "toy/source", "params": {"n": 3}},
              "after_fast": {"uses": "toy/gate", "inputs": {"x": "fast"}, "params": {"touch": str(done)}},
              "join": {"uses": "toy/add", "inputs": {"a": "slow", "b": "slow"}}}
    events = []
    r = run(stages, jobs=2, on_event=lambda e, rec: events.append((e, rec.id)))
    assert r.ok, r.records[r.failed].error if r.failed else ""
    assert events.index(("start", "after_fast")) < events.index(("done", "slow")) < events.index(("start", "join"))


def test_jobs_stop_after_a_failure_and_skip_dependents(run, toys):
    stages = {"src": {"uses": "toy/source"},
              "boom": {"uses": "toy/fail", "inputs": {"x": "src"}},
              "after": {"uses": "toy/evaluate", "inputs": {"x": "boom"}},
              "other": {"uses": "toy/source", "params": {"n": 2, "sleep": 0.2}}}
    r = run(stages, jobs=2)
    assert not r.ok and r.failed == "boom"
    assert r.records["after"].status == "skipped" and "boom failed" in r.records["after"].reason


def test_source_files_are_keyed_by_content_not_location(run, tmp_path, toys):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "numbers.txt").write_text("1 2 3")
    (b / "numbers.txt").write_text("1 2 3")
    r1 = run({"read": {"uses": "toy/reader", "params": {"path": str(a / "numbers.txt")}}}, dry_run=True)
    r2 = run({"read": {"uses": "toy/reader", "params": {"path": str(b / "numbers.txt")}}}, dry_run=True)
    assert r1.records["read"].key_inputs["sources"] == r2.records["read"].key_inputs["sources"]
    assert list(r1.records["read"].key_inputs["sources"]) == ["0:numbers.txt"]
    # (the keys differ only because the path is also a parameter)
