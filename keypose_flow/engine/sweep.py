"""Experiments: a base pipeline, named variants and grids of overrides, run through joblib.

Format::

    name: ablation                         # optional (default: the file's stem)
    base: ../walking.yaml                  # the pipeline, relative to this file ('pipeline:' also works)
    cache: ../../cache                     # optional, relative to this file
    set: {refine.seed: 1}                  # optional, applied to every variant
    variants:                              # optional (default: one variant 'base')
      full: {}
      no_background: {swap: {background: background/none}}
      few_particles: {set: {refine.n_particles: 20}}
    grid:                                  # optional; every variant x every grid point
      refine.n_particles: [50, 100, 200]   # STAGE.PARAM -> values (set)
      refine: [refiner/particle, refiner/none]   # STAGE -> plugins (swap)
    metrics:
      stage: evaluate                      # whose output artefact holds the metrics
      output: report                       # optional when the stage has one output
      keys: [metrics/mpjpe_mm, metrics/root_err_cm]   # paths inside the artefact

Variants share the cache, so stages whose keys coincide are computed once (the per-key locks make
concurrent variants wait for each other instead of recomputing).
"""
from __future__ import annotations

import contextlib
import csv
import itertools
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import yaml

from .. import textio
from . import yamlio
from .tables import markdown_lines
from .errors import PipelineError, Problem

__all__ = ["Experiment", "Variant", "SweepResult", "SweepError", "load_experiment", "run_sweep",
           "markdown_table", "write_csv", "run_variant"]

#: names that become parts of file names (experiments): no separators, no '..', no control characters
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
EXP_KEYS = ("name", "base", "pipeline", "cache", "set", "swap", "variants", "grid", "metrics", "description")


class SweepError(Exception):
    """A sweep that cannot start (unknown backend, backend not installed)."""


@dataclass
class Variant:
    """One row of the comparison: overrides applied to the base pipeline."""

    name: str
    sets: dict[str, Any] = field(default_factory=dict)
    swaps: dict[str, str] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)


@dataclass
class Experiment:
    """A parsed experiment file."""

    path: str
    name: str
    base: str
    cache: str | None
    variants: list[Variant]
    metrics_stage: str | None
    metrics_output: str | None
    metrics_keys: list[str]


@dataclass
class SweepResult:
    """Rows (one dict per variant: variant, settings, status, metrics) and the column order."""

    experiment: Experiment
    rows: list[dict]
    setting_columns: list[str]
    metric_columns: list[str]
    cache_root: Path


def _flatten_sets(d: Any, where: str, problems: list[Problem], path: str) -> dict[str, Any]:
    if d is None:
        return {}
    if not isinstance(d, dict):
        problems.append(Problem(path, None, f"{where}: 'set' must be a mapping STAGE.PARAM: VALUE",
                                "write e.g. set: {refine.n_particles: 50}"))
        return {}
    out = {}
    for k, v in d.items():
        if "." in str(k):
            out[str(k)] = v
        elif isinstance(v, dict):
            for p, pv in v.items():
                out[f"{k}.{p}"] = pv
        else:
            problems.append(Problem(path, None, f"{where}: set key {k!r} is not STAGE.PARAM",
                                    "write STAGE.PARAM: VALUE or STAGE: {PARAM: VALUE}"))
    return out


def load_experiment(path: str | os.PathLike) -> Experiment:
    """Parse and check an experiment file (raises :class:`PipelineError` naming file and key)."""
    p = str(path)
    problems: list[Problem] = []
    try:
        data = yamlio.safe_load(textio.read_text(p, "experiment file", 4 << 20), p, max_nodes=100_000,
                                max_chars=2_000_000)
    except textio.TextInputError as e:
        raise PipelineError([Problem(p, e.line, e.message, e.fix)]) from None
    if not isinstance(data, dict):
        raise PipelineError([Problem(p, 1, "an experiment must be a mapping with 'base:' and 'variants:'",
                                     "see the format in keypose_flow/engine/sweep.py or the README")])
    for k in data:
        if k not in EXP_KEYS:
            problems.append(Problem(p, None, f"unknown key {k!r}", f"allowed: {', '.join(EXP_KEYS)}"))
    base = data.get("base", data.get("pipeline"))
    here = Path(p).resolve().parent
    if not isinstance(base, str):
        problems.append(Problem(p, None, "missing 'base:' (the pipeline YAML, relative to this file)",
                                "add e.g. 'base: ../walking.yaml'"))
        base = ""
    elif not (here / base).is_file():
        problems.append(Problem(p, None, f"base pipeline {base!r} not found (resolved to {here / base})",
                                "fix the path; it is relative to the experiment file"))
    common_sets = _flatten_sets(data.get("set"), "top level", problems, p)
    common_swaps = data.get("swap") or {}
    raw_variants = data.get("variants") or {"base": {}}
    if isinstance(raw_variants, list):
        raw_variants = {str(v.get("name", f"v{i}")) if isinstance(v, dict) else f"v{i}": v
                        for i, v in enumerate(raw_variants)}
    if not isinstance(raw_variants, dict):
        problems.append(Problem(p, None, "'variants' must be a mapping NAME: {set: ..., swap: ...}",
                                "write e.g. variants: {full: {}, no_bg: {swap: {background: background/none}}}"))
        raw_variants = {"base": {}}
    grid = data.get("grid") or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        problems.append(Problem(p, None, "'grid' must map STAGE.PARAM (or STAGE for swaps) to a non-empty list",
                                "write e.g. grid: {refine.n_particles: [50, 100]}"))
        grid = {}
    variants: list[Variant] = []
    gkeys = list(grid)
    for vname, body in raw_variants.items():
        body = body or {}
        if not isinstance(body, dict):
            problems.append(Problem(p, None, f"variant {vname!r} must be a mapping with set/swap",
                                    "write e.g. few: {set: {refine.n_particles: 20}}"))
            continue
        extra = set(body) - {"set", "swap"}
        if extra:
            problems.append(Problem(p, None, f"variant {vname!r}: unknown keys {sorted(extra)}",
                                    "a variant has only 'set' and 'swap'"))
        vsets = dict(common_sets, **_flatten_sets(body.get("set"), f"variant {vname!r}", problems, p))
        vswaps = dict(common_swaps, **(body.get("swap") or {}))
        for combo in itertools.product(*[grid[k] for k in gkeys]) if gkeys else [()]:
            sets, swaps = dict(vsets), dict(vswaps)
            settings = {}
            for k, val in zip(gkeys, combo):
                if "." in k:
                    sets[k] = val
                else:
                    swaps[k] = val
                settings[k] = val
            label = str(vname) + ("" if not combo else "[" + ", ".join(f"{k}={v}" for k, v in
                                                                      zip(gkeys, combo)) + "]")
            settings.update({k: v for k, v in sets.items() if k not in settings})
            settings.update({k: v for k, v in swaps.items() if k not in settings})
            variants.append(Variant(label, sets, swaps, settings))
    m = data.get("metrics") or {}
    if m and (not isinstance(m, dict) or not isinstance(m.get("stage"), str)
              or not isinstance(m.get("keys", []), list)):
        problems.append(Problem(p, None, "'metrics' must be {stage: STAGE, keys: [path/in/artefact, ...]}",
                                "write e.g. metrics: {stage: evaluate, keys: [metrics/mpjpe_mm]}"))
        m = {}
    cache = data.get("cache")
    if cache is not None and not isinstance(cache, str):
        problems.append(Problem(p, None, "'cache' must be a folder path (string)", "write e.g. 'cache: ../cache'"))
        cache = None
    name = data.get("name") or Path(p).stem
    if not isinstance(name, str) or not NAME_RE.match(name):
        problems.append(Problem(p, None, f"experiment name {textio.short(name, 60)} is not allowed (it becomes "
                                "part of a file name)", "use letters, digits, '_', '-' and '.', starting with "
                                "a letter or digit, at most 100 characters"))
        name = "experiment"
    if problems:
        raise PipelineError(problems)
    return Experiment(p, name, str(here / base),
                      str(here / cache) if cache else None, variants, m.get("stage"), m.get("output"),
                      [str(k) for k in m.get("keys", [])])


def _metric(art: dict, path: str) -> Any:
    node: Any = art
    for part in path.split("/"):
        if not isinstance(node, dict) or part not in node:
            return f"missing {path}"
        node = node[part]
    if isinstance(node, np.ndarray):
        return node.item() if node.size == 1 else f"array{tuple(node.shape)}"
    return node


def run_variant(base: str, sets: dict, swaps: dict, cache_dir: str, metrics_stage: str | None,
                metrics_output: str | None, metrics_keys: list[str]) -> dict:
    """Run one variant (a top-level function so process backends can pickle it)."""
    from .runner import run_pipeline
    t0 = time.perf_counter()
    row: dict[str, Any] = {"status": "ok", "ran": 0, "hit": 0, "error": None}
    try:
        res = run_pipeline(base, sets=sets, swaps=swaps, cache_dir=cache_dir, progress_factory=None)
    except PipelineError as e:
        row.update(status="invalid", error=str(e), seconds=time.perf_counter() - t0)
        return row
    row["ran"] = sum(1 for r in res.records.values() if r.status == "ran")
    row["hit"] = sum(1 for r in res.records.values() if r.status == "hit")
    row["manifest"] = str(res.manifest_path)
    if not res.ok:
        rec = res.records[res.failed]
        row.update(status="failed", error=f"{rec.id} ({rec.plugin}): {rec.error}")
    elif metrics_stage:
        if metrics_stage not in res.records:
            row.update(status="failed", error=f"metrics stage {metrics_stage!r} is not in the pipeline")
        else:
            try:
                art = res.artefact(metrics_stage, metrics_output)
                for k in metrics_keys:
                    row[k] = _metric(art, k)
            except (KeyError, ValueError) as e:
                row.update(status="failed", error=f"reading metrics: {e}")
    row["seconds"] = time.perf_counter() - t0
    return row


BACKENDS = ("loky", "threading", "multiprocessing", "sequential", "dask", "ray")


@contextlib.contextmanager
def backend_context(name: str, scheduler: str | None = None, verbose: int = 0,
                    n_workers: int | None = None) -> Iterator[None]:
    """A joblib backend for ``name``; for ``dask``, a ``distributed.Client`` that is closed on exit.

    Parameters
    ----------
    name : str
        One of :data:`BACKENDS` (dask/ray when installed).
    scheduler : str, optional
        dask only: the scheduler's address (``tcp://HOST:8786``); default ``$DASK_SCHEDULER_ADDRESS``,
        else a local cluster of ``n_workers`` single-threaded worker processes.
    verbose : int
        dask's own loggers (``distributed``, ``dask``) stay at WARNING unless ``verbose`` > 0.

    Raises
    ------
    SweepError
        Unknown backend, backend not installed, scheduler unreachable, ``scheduler`` without dask.
    """
    from joblib import parallel_config
    if name not in BACKENDS:
        raise SweepError(f"unknown --backend {name!r}; use {', '.join(BACKENDS)}")
    if scheduler and name != "dask":
        raise SweepError(f"--scheduler {scheduler} needs --backend dask (got --backend {name})")
    if name in ("loky", "threading", "multiprocessing", "sequential"):
        with parallel_config(backend=name):
            yield
        return
    if name == "dask":
        try:
            from dask.distributed import Client
        except ImportError:
            raise SweepError("--backend dask needs dask.distributed: pip install 'dask[distributed]' "
                             "(or use the default loky backend)") from None
        import logging
        level = logging.INFO if verbose else logging.WARNING
        for lg in ("distributed", "dask", "tornado", "bokeh"):
            logging.getLogger(lg).setLevel(level)
        address = scheduler or os.environ.get("DASK_SCHEDULER_ADDRESS") or None
        try:
            if address:
                client = Client(address, timeout="10s")
            else:
                client = Client(n_workers=max(1, n_workers or 1), threads_per_worker=1, dashboard_address=None)
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(f"--backend dask: cannot connect to the scheduler {address or '(local)'}: "
                             f"{type(e).__name__}: {e}") from None
        try:
            with parallel_config(backend="dask"):
                yield
        finally:
            client.close()
        return
    try:
        import ray
        from ray.util.joblib import register_ray
    except ImportError:
        raise SweepError("--backend ray needs ray: pip install 'ray[default]' "
                         "(or use the default loky backend)") from None
    register_ray()
    if not ray.is_initialized():
        ray.init()
    with parallel_config(backend="ray"):
        yield


def _backend(name: str) -> Any:
    """A joblib backend context for ``name`` (kept for callers; see :func:`backend_context`)."""
    return backend_context(name)


def run_sweep(exp: Experiment, *, cache_dir: str | os.PathLike | None = None, jobs: int = 1,
              backend: str = "loky", on_variant: Callable[[dict], None] | None = None,
              scheduler: str | None = None, verbose: int = 0) -> SweepResult:
    """Run every variant (in parallel through joblib) and collect the metrics.

    Parameters
    ----------
    cache_dir : path, optional
        Default: the experiment's ``cache:``, else the base pipeline's default.
    jobs : int
        Variants run at once.
    backend : str
        joblib backend (``loky`` default; ``dask``/``ray`` when installed).
    scheduler : str, optional
        With ``backend="dask"``: the scheduler address (see :func:`backend_context`).
    """
    from joblib import Parallel, delayed

    from .runner import default_cache_dir
    from .spec import load_spec
    if cache_dir is None:
        if exp.cache:
            cache_dir = exp.cache
        else:
            spec = load_spec(exp.base)
            cache_dir = default_cache_dir(spec.cache, spec.base_dir)
    cache_root = Path(cache_dir).resolve()
    # validate every variant up front so a typo fails before anything runs
    from .runner import prepare
    problems = []
    for v in exp.variants:
        try:
            prepare(exp.base, sets=v.sets, swaps=v.swaps, cache_dir=cache_root)
        except PipelineError as e:
            problems.extend(Problem(p.file, p.line, f"variant {v.name}: {p.message}", p.fix) for p in e.problems)
    if problems:
        raise PipelineError(problems)
    ctx = backend_context(backend, scheduler, verbose, n_workers=jobs)
    with ctx:
        rows = Parallel(n_jobs=jobs, return_as="generator")(
            delayed(run_variant)(exp.base, v.sets, v.swaps, str(cache_root), exp.metrics_stage,
                                 exp.metrics_output, exp.metrics_keys) for v in exp.variants)
        out = []
        for v, row in zip(exp.variants, rows):
            row = {"variant": v.name, **v.settings, **row}
            out.append(row)
            if on_variant is not None:
                on_variant(row)
    setting_cols: list[str] = []
    for v in exp.variants:
        for k in v.settings:
            if k not in setting_cols:
                setting_cols.append(k)
    return SweepResult(exp, out, setting_cols, list(exp.metrics_keys), cache_root)


def markdown_table(res: SweepResult) -> list[str]:
    """The comparison table as markdown lines."""
    cols = ["variant"] + res.setting_columns + res.metric_columns + ["status", "ran", "hit", "seconds"]
    return markdown_lines(cols, res.rows)


def write_csv(res: SweepResult, path: str | os.PathLike) -> Path:
    """Write the comparison table as CSV (with the error column)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = ["variant"] + res.setting_columns + res.metric_columns + ["status", "ran", "hit", "seconds", "error"]
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in res.rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    return p
