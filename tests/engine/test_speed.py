"""Issue 18 (speed) engine behaviour: deciding that a stage is cached imports nothing heavy, the
fingerprinter locates modules without importing their packages, the default stage parallelism."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from keypose_flow.engine.fingerprint import Fingerprinter, find_spec_without_import
from keypose_flow.engine.runner import default_jobs
from keypose_flow.textio import InputError

ROOT = Path(__file__).resolve().parents[2]

#: libraries that deciding a cache hit of the default pipelines must not import (each costs 0.03-0.4 s;
#: OpenCV and h5py through ``keypose_flow.lazy``)
HEAVY = ("scipy", "scipy.ndimage", "scipy.optimize", "scipy.signal", "scipy.interpolate", "scipy.spatial",
         "matplotlib", "cv2", "h5py", "multiprocessing", "keypose_flow.calibration", "keypose_flow.persons")


@pytest.fixture
def loud_package(tmp_path, monkeypatch):
    """A package whose ``__init__`` fails when imported, with an importable-looking submodule."""
    pkg = tmp_path / "loudpkg_kpf"
    (pkg / "inner").mkdir(parents=True)
    (pkg / "__init__.py").write_text("raise RuntimeError('the package was imported')\n")
    (pkg / "inner" / "__init__.py").write_text("raise RuntimeError('the subpackage was imported')\n")
    (pkg / "inner" / "leaf.py").write_text("from loudpkg_kpf import other\nX = 1\n")
    (pkg / "other.py").write_text("Y = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield pkg
    for m in [m for m in sys.modules if m.startswith("loudpkg_kpf")]:
        del sys.modules[m]


def test_find_spec_without_import_does_not_run_parent_packages(loud_package):
    spec = find_spec_without_import("loudpkg_kpf.inner.leaf")
    assert spec is not None and Path(spec.origin) == loud_package / "inner" / "leaf.py"
    assert spec.submodule_search_locations is None
    pkg = find_spec_without_import("loudpkg_kpf.inner")
    assert pkg is not None and pkg.submodule_search_locations is not None
    assert find_spec_without_import("loudpkg_kpf.nothing_here") is None
    assert find_spec_without_import("loudpkg_kpf.other.not_a_package") is None
    assert not any(m.startswith("loudpkg_kpf") for m in sys.modules)


def test_fingerprint_follows_imports_without_importing(loud_package):
    fp = Fingerprinter(first_party=["loudpkg_kpf"]).fingerprint("loudpkg_kpf.inner.leaf")
    assert set(fp) == {"loudpkg_kpf.inner.leaf", "loudpkg_kpf.other"}
    assert all(d != "unlocatable" for d in fp.values())
    assert not any(m.startswith("loudpkg_kpf") for m in sys.modules)
    # the same digests as when located through the ordinary (importing) path would give
    (loud_package / "other.py").write_text("Y = 3\n")
    assert Fingerprinter(first_party=["loudpkg_kpf"]).fingerprint("loudpkg_kpf.inner.leaf")[
        "loudpkg_kpf.other"] != fp["loudpkg_kpf.other"]


@pytest.mark.parametrize("pipeline", ["pipelines/walking.yaml", "pipelines/golf.yaml"])
def test_deciding_a_cache_hit_imports_nothing_heavy(pipeline, tmp_path):
    """Everything a cached rerun does before loading an artefact — load and validate the pipeline, import
    every stage's module, fingerprint its code, list its source files, plan — in a fresh interpreter,
    after a first run has written the cache's plugin index (a rerun's situation)."""
    code = textwrap.dedent(f"""
        import json, sys
        from keypose_flow.engine.runner import Runner, prepare
        p = prepare({pipeline!r}, cache_dir={str(tmp_path / 'cache')!r})
        for st in p.pipeline.stages.values():
            p.fingerprinter.fingerprint(st.cls.__module__)
            st.cls().source_files(st.params)
        Runner(p, dry_run=True).run()
        print(json.dumps(sorted(m for m in sys.modules)))
    """)
    env = {**os.environ, "KEYPOSE_FLOW_CACHE": str(tmp_path / "cache")}
    for _ in range(2):     # the first writes the plugin index; the second is the rerun measured
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env)
        assert out.returncode == 0, out.stderr[-3000:]
    mods = set(json.loads(out.stdout.strip().splitlines()[-1]))
    assert "keypose_flow.engine.runner" in mods
    heavy = sorted(m for m in mods if m in HEAVY)
    assert not heavy, f"{pipeline}: a cache decision imported {heavy}; import them inside the functions"


def test_default_jobs_is_the_cores_or_the_environment(monkeypatch):
    monkeypatch.delenv("KEYPOSE_FLOW_JOBS", raising=False)
    n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    assert default_jobs() == max(1, n)
    monkeypatch.setenv("KEYPOSE_FLOW_JOBS", "3")
    assert default_jobs() == 3
    for bad in ("two", "0", "-1"):
        monkeypatch.setenv("KEYPOSE_FLOW_JOBS", bad)
        with pytest.raises(InputError, match="KEYPOSE_FLOW_JOBS"):
            default_jobs()
    monkeypatch.delenv("KEYPOSE_FLOW_JOBS")
    from joblib import Parallel, delayed
    from joblib.externals.loky import get_reusable_executor
    get_reusable_executor().shutdown(wait=True)   # workers started earlier carry their start's environment
    assert Parallel(n_jobs=2, backend="loky")(delayed(default_jobs)() for _ in range(2)) == [1, 1]


def test_runner_runs_independent_stages_at_once_by_default(run, toys, tmp_path, monkeypatch):
    """No ``jobs`` given: 'a' waits for a file that only the independent stage 'b' writes, so one stage at
    a time fails ('a' times out); two at a time succeeds. ``KEYPOSE_FLOW_JOBS=1`` is the sequential run."""
    flag = tmp_path / "b.done"
    stages = {"a": {"uses": "toy/gate", "params": {"wait_for": str(flag), "timeout": 5.0}},
              "b": {"uses": "toy/gate", "params": {"touch": str(flag)}},
              "join": {"uses": "toy/add", "inputs": {"a": "a", "b": "b"}}}
    monkeypatch.setenv("KEYPOSE_FLOW_JOBS", "2")
    r = run(stages)
    assert r.ok, r.records[r.failed].error if r.failed else ""
    assert {s: rec.status for s, rec in r.records.items()} == {"a": "ran", "b": "ran", "join": "ran"}
    flag.unlink()
    monkeypatch.setenv("KEYPOSE_FLOW_JOBS", "1")
    r1 = run({**stages, "a": {**stages["a"], "params": {"wait_for": str(flag), "timeout": 0.3}}},
             cache_dir=tmp_path / "cache_sequential")
    assert r1.records["a"].status == "failed" and "did not appear" in r1.records["a"].error
    assert r1.records["b"].status == "ran" and r1.records["join"].status == "skipped"


@pytest.mark.parametrize("user_value, want", [(None, False), ("1", True)])
def test_the_command_line_turns_numpy_huge_pages_off_unless_the_user_set_it(user_value, want):
    """keypose-flow sets NUMPY_MADVISE_HUGEPAGE=0 before numpy loads (no compaction stalls on large
    temporaries); a value in the environment is kept."""
    code = ("import sys, atexit\nfrom keypose_flow.cli import main\nsys.argv = ['keypose-flow', 'plugins']\n"
            "def report():\n    import importlib\n    try:\n"
            "        ma = importlib.import_module('numpy._core.multiarray')   # numpy 2\n"
            "        ma._get_madvise_hugepage\n    except (ImportError, AttributeError):\n"
            "        ma = importlib.import_module('numpy.core.multiarray')    # numpy 1.26\n"
            "    print('HUGEPAGE', ma._get_madvise_hugepage())\n"
            "atexit.register(report)\nmain()\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMPY_MADVISE_HUGEPAGE"}
    if user_value is not None:
        env["NUMPY_MADVISE_HUGEPAGE"] = user_value
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert f"HUGEPAGE {want}" in out.stdout
