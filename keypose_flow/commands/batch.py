"""``keypose-flow batch``: one pipeline over many scene bundles, one summary table.

::

    keypose-flow batch pipelines/walking.yaml --scenes scenes/ --jobs 2 --out batch.csv

Every subfolder of ``--scenes`` holding a ``camera.yaml`` is a bundle (docs/scenes.md). For each bundle
the pipeline runs with its source stage (``--source-stage``, default: the pipeline's only ``source/*``
stage) pointed at the bundle (``--set SOURCE.bundle=<folder>``); the source plugin must have a
``bundle`` parameter (``source/video`` has; swap a ``source/synthetic`` stage with
``--swap scene=source/video``). All runs share one cache, so the stages that do not depend on the
bundle (motion model, templates) are computed once and are cache hits for every other bundle; the
engine's per-key locks make concurrent runs wait for each other instead of computing twice. Bundles run
in parallel through joblib (``--jobs``, ``--backend``).

A bundle without ``groundtruth.h5`` runs without the pipeline's ``evaluate/*`` stages (and what
depends on them); with ground truth, the scalar metrics of the evaluate stage become columns of the
table. Each row also has the status (ok / failed / invalid), the seconds, the number of stages run and
of cache hits, and the number of warnings (diagnostics) with their codes. A failed bundle does not stop
the others; the exit code is 1 when any bundle failed, 2 when the pipeline or the options are invalid.

Python API: :func:`run_batch` returns a :class:`BatchResult`.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from keypose_flow.engine import yamlio
from keypose_flow.engine.tables import markdown_lines

__all__ = ["register", "find_bundles", "run_batch", "run_bundle", "BatchResult", "BatchError",
           "markdown_table", "write_csv"]

BASE_COLUMNS = ["bundle", "status", "seconds", "ran", "hit"]
TAIL_COLUMNS = ["warnings", "codes"]


class BatchError(Exception):
    """A batch that cannot start (no bundles, no source stage, ...); the message says how to fix it."""


@dataclass
class BatchResult:
    """One row per bundle (dicts keyed by :attr:`columns`, plus ``error``) and the table's columns."""

    rows: list[dict]
    columns: list[str]
    cache_root: Path
    source_stage: str
    evaluate_stages: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(r["status"] == "ok" for r in self.rows)


def find_bundles(scenes: str | os.PathLike) -> list[Path]:
    """Subfolders of ``scenes`` with a ``camera.yaml``, sorted by name."""
    root = Path(scenes)
    if not root.is_dir():
        raise BatchError(f"batch: --scenes {root} is not a folder; give a folder whose subfolders are scene "
                         "bundles (each with a camera.yaml, see docs/scenes.md)")
    out = sorted(p for p in root.iterdir() if p.is_dir() and (p / "camera.yaml").is_file())
    if not out:
        raise BatchError(f"batch: no scene bundle in {root} (no subfolder has a camera.yaml); write bundles "
                         "with `keypose-flow synth ... --out DIR/NAME` or see docs/scenes.md")
    return out


def _stage_of(override: Any, sep: str) -> str:
    if isinstance(override, tuple):
        return str(override[0]).split(".")[0]
    return str(override).split(sep)[0].split(".")[0].strip()


def _flat_metrics(art: dict) -> dict[str, Any]:
    """Scalar leaves of an evaluation artefact's ``metrics`` group (or of the artefact itself)."""
    node = art.get("metrics", art) if isinstance(art, dict) else {}
    out = {}
    for k, v in node.items():
        if isinstance(v, np.ndarray) and v.size == 1:
            v = v.item()
        if isinstance(v, (bool, np.bool_)):
            v = bool(v)
        if isinstance(v, (int, float, np.integer, np.floating)):
            out[str(k)] = float(v) if isinstance(v, (float, np.floating)) else int(v)
    return out


def run_bundle(pipeline: str | dict, base_dir: str | None, bundle: str, source_stage: str, sets: list,
               swaps: list, cache_dir: str, evaluate_stages: list[str]) -> dict:
    """Run the pipeline on one bundle and summarise it (a top-level function: process backends pickle it)."""
    from keypose_flow.engine.errors import PipelineError
    from keypose_flow.engine.runner import run_pipeline

    t0 = time.perf_counter()
    row: dict[str, Any] = {"bundle": Path(bundle).name, "status": "ok", "ran": 0, "hit": 0, "warnings": 0,
                           "codes": "", "error": None}
    try:
        res = run_pipeline(pipeline, sets=list(sets) + [(f"{source_stage}.bundle", str(bundle))],
                           swaps=list(swaps), cache_dir=cache_dir, base_dir=base_dir, progress_factory=None)
    except PipelineError as e:
        row.update(status="invalid", error=str(e), seconds=time.perf_counter() - t0)
        return row
    except Exception as e:  # noqa: BLE001 - one broken bundle must not stop the batch
        row.update(status="failed", error=f"{type(e).__name__}: {e}", seconds=time.perf_counter() - t0)
        return row
    st = Counter(r.status for r in res.records.values())
    row["ran"], row["hit"] = st.get("ran", 0), st.get("hit", 0)
    diags = res.diagnostics()
    codes = Counter(str(d.get("code", "?")) for _, d in diags)
    row["warnings"] = len(diags)
    row["codes"] = " ".join(f"{c}x{n}" if n > 1 else c for c, n in sorted(codes.items()))
    row["manifest"] = str(res.manifest_path)
    if not res.ok:
        rec = res.records[res.failed]
        row.update(status="failed", error=f"{rec.id} ({rec.plugin}): {rec.error}")
    else:
        for sid in evaluate_stages:
            if sid not in res.records:
                continue
            try:
                outs = list(res.pipeline.stages[sid].cls.outputs)
                metrics = _flat_metrics(res.artefact(sid, outs[0]))
            except (KeyError, ValueError) as e:
                row.update(status="failed", error=f"reading the metrics of {sid}: {e}")
                break
            prefix = f"{sid}/" if len(evaluate_stages) > 1 else ""
            row.update({prefix + k: v for k, v in metrics.items()})
    row["seconds"] = time.perf_counter() - t0
    return row


def _without(data: dict, drop: set[str]) -> dict:
    d = dict(data)
    d["stages"] = {k: v for k, v in data["stages"].items() if k not in drop}
    return d


def run_batch(pipeline: str | os.PathLike, scenes: str | os.PathLike, *, jobs: int = 1,
              backend: str = "loky", cache_dir: str | os.PathLike | None = None, sets: list | None = None,
              swaps: list | None = None, source_stage: str | None = None,
              on_row: Callable[[dict], None] | None = None, scheduler: str | None = None,
              verbose: int = 0) -> BatchResult:
    """Run ``pipeline`` on every bundle under ``scenes`` (see the module docstring).

    Parameters
    ----------
    pipeline : path
        Pipeline YAML.
    scenes : path
        Folder whose subfolders with a ``camera.yaml`` are the bundles.
    jobs : int
        Bundles run at once (joblib).
    backend : str
        joblib backend: ``loky`` (processes, default), ``threading``, ``multiprocessing``, ``sequential``,
        ``dask`` (``scheduler``: its address; the client is closed at the end), ``ray``.
    scheduler : str, optional
        With ``backend="dask"``: the scheduler address (default ``$DASK_SCHEDULER_ADDRESS``, else local).
    cache_dir : path, optional
        Default: the pipeline's ``cache:``, ``$KEYPOSE_FLOW_CACHE`` or ``./cache``.
    sets, swaps : lists of "STAGE.PARAM=VALUE" / "STAGE=KIND/NAME"
        Applied to every bundle.
    source_stage : str, optional
        The stage whose ``bundle`` parameter is set (default: the only ``source/*`` stage).
    on_row : callable, optional
        Called with each bundle's row as it finishes.

    Raises
    ------
    BatchError
        No bundle, no (or an ambiguous) source stage, a source plugin without ``bundle``, bad backend.
    PipelineError
        Invalid pipeline or overrides (nothing has run).
    """
    from joblib import Parallel, delayed

    from keypose_flow.engine.runner import default_cache_dir, prepare
    from keypose_flow.engine.sweep import BACKENDS, SweepError, backend_context

    if backend not in BACKENDS:
        raise BatchError(f"batch: unknown --backend {backend!r}; use {', '.join(BACKENDS)}")
    if scheduler and backend != "dask":
        raise BatchError(f"batch: --scheduler {scheduler} needs --backend dask")
    bundles = find_bundles(scenes)
    sets, swaps = list(sets or []), list(swaps or [])
    pipeline = str(Path(pipeline).resolve())
    # validate once, with the first bundle, before anything runs
    prep = prepare(pipeline, sets=sets, swaps=swaps, cache_dir=cache_dir)
    pl = prep.pipeline
    sources = [s for s in pl.order if pl.stages[s].plugin_id.startswith("source/")]
    if source_stage is None:
        if len(sources) != 1:
            raise BatchError(f"batch: the pipeline has {len(sources)} source/* stages "
                             f"({', '.join(sources) or 'none'}); name the one to point at the bundles with "
                             "--source-stage ID")
        source_stage = sources[0]
    elif source_stage not in pl.stages:
        raise BatchError(f"batch: --source-stage {source_stage!r} is not a stage of {pl.name}; stages: "
                         f"{', '.join(pl.order)}")
    st = pl.stages[source_stage]
    if "bundle" not in {f.name for f in dataclasses.fields(st.cls.Params)}:
        raise BatchError(f"batch: stage {source_stage!r} uses {st.plugin_id}, which has no 'bundle' parameter; "
                         f"add --swap {source_stage}=source/video (it reads a bundle folder)")
    evaluate = [s for s in pl.order if pl.stages[s].plugin_id.startswith("evaluate/")]
    drop = set(evaluate)
    for s in evaluate:
        drop |= pl.downstream(s)
    cache_root = Path(cache_dir).resolve() if cache_dir is not None else \
        default_cache_dir(pl.cache, pl.base_dir)
    prepare(pipeline, sets=sets + [(f"{source_stage}.bundle", str(bundles[0]))], swaps=swaps,
            cache_dir=cache_root)
    data = yamlio.safe_load(Path(pipeline).read_text(encoding="utf-8"))
    data.setdefault("name", pl.name)
    no_gt = _without(data, drop)
    no_gt_sets = [o for o in sets if _stage_of(o, "=") not in drop]
    no_gt_swaps = [o for o in swaps if _stage_of(o, "=") not in drop]

    def task(b: Path):
        if (b / "groundtruth.h5").is_file() or not drop:
            return delayed(run_bundle)(pipeline, None, str(b.resolve()), source_stage, sets, swaps,
                                       str(cache_root), evaluate)
        return delayed(run_bundle)(no_gt, pl.base_dir, str(b.resolve()), source_stage, no_gt_sets,
                                   no_gt_swaps, str(cache_root), [])

    rows = []
    try:
        with backend_context(backend, scheduler, verbose, n_workers=jobs):
            for row in Parallel(n_jobs=max(1, int(jobs)), return_as="generator")(task(b) for b in bundles):
                rows.append(row)
                if on_row is not None:
                    on_row(row)
    except SweepError as e:
        raise BatchError(f"batch: {e}") from None
    metric_cols: list[str] = []
    for r in rows:
        for k in r:
            if k not in BASE_COLUMNS + TAIL_COLUMNS + ["error", "manifest"] and k not in metric_cols:
                metric_cols.append(k)
    return BatchResult(rows, BASE_COLUMNS + metric_cols + TAIL_COLUMNS, cache_root, source_stage, evaluate)


def markdown_table(res: BatchResult) -> list[str]:
    """The summary as markdown lines."""
    return markdown_lines(res.columns, res.rows)


def write_csv(res: BatchResult, path: str | os.PathLike) -> Path:
    """The summary as CSV (with the ``error`` column)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    cols = res.columns + ["error"]
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in res.rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in cols])
    return p


def cmd_batch(args: argparse.Namespace) -> int:
    def progress(row: dict) -> None:
        sys.stdout.write(f"  {row['bundle']}: {row['status']} ({row['seconds']:.1f} s, {row['ran']} ran, "
                         f"{row['hit']} hit, {row['warnings']} warnings)\n")
        sys.stdout.flush()

    try:
        res = run_batch(args.pipeline, args.scenes, jobs=args.jobs, backend=args.backend, cache_dir=args.cache,
                        sets=args.set, swaps=args.swap, source_stage=args.source_stage, on_row=progress,
                        scheduler=args.scheduler, verbose=getattr(args, "verbose", 0))
    except BatchError as e:
        sys.stderr.write(f"{e}\n")
        return 2
    sys.stdout.write("\n" + "\n".join(markdown_table(res)) + "\n\n")
    out = Path(args.out) if args.out else res.cache_root / "runs" / \
        f"batch-{Path(args.pipeline).stem}-{time.strftime('%Y%m%dT%H%M%S')}.csv"
    write_csv(res, out)
    n_ok = sum(r["status"] == "ok" for r in res.rows)
    sys.stdout.write(f"{n_ok} of {len(res.rows)} bundles ok; "
                     f"{sum(r['ran'] for r in res.rows)} stages ran, {sum(r['hit'] for r in res.rows)} hits; "
                     f"CSV: {out}\n")
    for r in res.rows:
        if r["status"] != "ok":
            sys.stderr.write(f"bundle {r['bundle']} {r['status']}: {r['error']}\n")
    return 0 if res.ok else 1


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--jobs must be an integer, got {text[:40]!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"--jobs must be >= 1, got {v}")
    return v


def register(subparsers) -> None:
    """Add ``batch`` to the ``keypose-flow`` parser."""
    p = subparsers.add_parser("batch", help="run one pipeline over many scene bundles; one summary table",
                              description="Run PIPELINE on every subfolder of --scenes that holds a "
                              "camera.yaml, sharing the cache, in parallel; print a markdown summary and "
                              "write it as CSV.")
    p.add_argument("pipeline", help="pipeline YAML file")
    p.add_argument("--scenes", required=True, metavar="DIR", help="folder of scene bundles")
    p.add_argument("--jobs", "-j", type=_positive, default=1, help="bundles run at once")
    p.add_argument("--backend", default="loky", help="joblib backend: loky (processes, default), threading, "
                   "multiprocessing, sequential, dask (with --scheduler ADDRESS) or ray")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: the scheduler, e.g. "
                   "tcp://host:8786 (default $DASK_SCHEDULER_ADDRESS, else a local cluster)")
    p.add_argument("--cache", metavar="DIR", help="cache root (default: the pipeline's 'cache:', "
                   "$KEYPOSE_FLOW_CACHE, or ./cache)")
    p.add_argument("--out", metavar="TABLE.csv", help="CSV summary (default: CACHE/runs/batch-NAME-TIME.csv)")
    p.add_argument("--source-stage", metavar="ID", help="stage pointed at each bundle (default: the only "
                   "source/* stage)")
    p.add_argument("--set", action="append", default=[], metavar="STAGE.PARAM=VALUE",
                   help="override a parameter for every bundle")
    p.add_argument("--swap", action="append", default=[], metavar="STAGE=KIND/NAME",
                   help="use another plugin for a stage, for every bundle")
    p.set_defaults(func=cmd_batch)
