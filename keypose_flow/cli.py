"""``keypose-flow``: the command line of the workflow engine.

Built-in sub-commands: run, status, explain, dag, plugins, show, cache {ls, verify, gc}, sweep. Every
module in :mod:`keypose_flow.commands` with a ``register(subparsers)`` function adds its own (a broken
one is reported and skipped). Exit codes: 0 success, 1 a stage or check failed, 2 invalid pipeline
or usage.
"""
from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import pkgutil
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["main", "build_parser"]

log = logging.getLogger("keypose_flow.cli")
BUILTIN = ("run", "status", "explain", "dag", "plugins", "show", "cache", "sweep")


# ---------------------------------------------------------------------------- helpers
def _out(line: str = "") -> None:
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def _err(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _setup_logging(verbose: int) -> None:
    level = logging.DEBUG if verbose > 1 else logging.INFO if verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    logging.getLogger("keypose_flow.progress").setLevel(logging.INFO)


def _prepare(args: argparse.Namespace, sets: Any = None, swaps: Any = None):
    from .engine.runner import prepare
    return prepare(args.pipeline, sets=sets if sets is not None else getattr(args, "set", None),
                   swaps=swaps if swaps is not None else getattr(args, "swap", None),
                   cache_dir=getattr(args, "cache", None))


def _cache(args: argparse.Namespace):
    from .engine.cache import Cache
    from .engine.runner import default_cache_dir
    return Cache(args.cache) if args.cache else Cache(default_cache_dir())


def _count(minimum: int, what: str):
    """An argparse type: an integer >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} must be an integer, got {text[:40]!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{what} must be >= {minimum}, got {v}")
        return v
    return parse


def _check_output_file(path: str | None, option: str) -> None:
    """Refuse an output path that cannot be written, before anything runs (exit 2)."""
    if not path:
        return
    from .textio import InputError
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{option} {path}: is a folder; give a file name, e.g. {Path(path) / 'run.json'}")
    if p.exists() and not p.is_file():
        raise InputError(f"{option} {path}: exists and is not a regular file; give a file name")
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK):
        raise InputError(f"{option} {path}: cannot create it under {parent} (not a writable folder)")


def _status_line(rec: Any) -> str:
    """``  id  plugin  hit|ran  seconds  (reason)``."""
    line = f"  {rec.id:<22} {rec.plugin:<30} {rec.status:<6} {rec.seconds:8.2f} s"
    return line + (f"   ({rec.reason})" if rec.reason else "")


# ---------------------------------------------------------------------------- run
def cmd_run(args: argparse.Namespace) -> int:
    from .engine.runner import Runner

    _check_output_file(args.manifest, "--manifest")
    prepared = _prepare(args)
    lines_printed: set[str] = set()

    def on_event(event: str, rec: Any) -> None:
        if event == "wait":
            _err(f"  {rec.id}: waiting for another process computing the same key")
        elif event == "done":
            lines_printed.add(rec.id)
            if rec.status == "failed":
                _out(f"  {rec.id:<22} {rec.plugin:<30} FAILED {rec.seconds:8.2f} s")
            else:
                _out(_status_line(rec))
            for note in rec.notes:
                _out(f"      note: {note}")

    runner = Runner(prepared, jobs=args.jobs, force=args.force or (), from_=args.from_, until=args.until,
                    dry_run=args.dry_run, on_event=on_event)
    if args.dry_run:
        runner.run()
        _out(f"dry run of {prepared.pipeline.name} (cache {prepared.cache.root}):")
        for sid in runner.selected:
            r = runner.records[sid]
            verb = "hit " if r.status == "cached" else "RUN "
            _out(f"  {verb} {sid:<22} {r.plugin:<30} {r.reason if r.status != 'cached' else 'cached'}")
            for note in r.notes:
                _out(f"        note: {note}")
        n = sum(1 for r in runner.records.values() if r.status == "would-run")
        _out(f"{n} of {len(runner.selected)} stages would run")
        return 0
    _out(f"running {prepared.pipeline.name}: {len(runner.selected)} stages, cache {prepared.cache.root}")
    result = runner.run()
    if args.manifest:
        from .engine.cache import atomic_write_text
        Path(args.manifest).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(args.manifest), json.dumps(result.as_json(), indent=1, sort_keys=True,
                                                          default=str))
    counts: dict[str, int] = {}
    for r in result.records.values():
        counts[r.status] = counts.get(r.status, 0) + 1
    _out(f"{len(result.records)} stages: " + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())) +
         f" in {result.seconds:.2f} s; run manifest {result.manifest_path}")
    diags = result.diagnostics()
    if diags:
        _out(f"diagnostics ({len(diags)}):")
        for sid, d in diags:
            cached = " (cached)" if result.records[sid].status == "hit" else ""
            _out(f"  {sid}: {d.get('code')}: {d.get('message')}{cached}")
    if not result.ok:
        return _report_failures(result, args.verbose)
    return 0


def _report_failures(result: Any, verbose: int) -> int:
    """Every failed stage (an input error in one line; a stage bug with its traceback tail and the
    command that resumes from it) and what was skipped because of each; the exit code."""
    _err("")
    skipped = result.skipped_because()
    for sid in result.failures:
        rec = result.records[sid]
        if rec.input_error:
            _err(f"error: stage {rec.id!r} ({rec.plugin}): {_one_line(rec.message or rec.error)}")
            if rec.traceback and verbose:
                _err(rec.traceback)
        else:
            _err(f"stage {rec.id!r} ({rec.plugin}) failed: {_one_line(rec.error)}")
            if rec.traceback and verbose:
                _err(rec.traceback)
            elif rec.traceback:
                tb = [ln for ln in rec.traceback.strip().splitlines() if ln.strip()]
                _err("  " + "\n  ".join(tb[-6:]))
                _err("  (add -v for the full traceback)")
        if skipped.get(sid):
            _err(f"  skipped because {sid} failed: {', '.join(skipped[sid])}")
    others = [s for s in result.pipeline.order if s in result.records and result.records[s].status in
              ("ran", "hit")]
    if others:
        _err(f"still done: {len(others)} stages that do not depend on a failed one")
    if result.input_errors_only:
        _err("fix the input named above and run again (exit code 2: invalid input)")
        return 2
    _err(f"after fixing it, resume with:\n  {result.resume_command}")
    return 1


def _one_line(text: str | None, limit: int = 600) -> str:
    s = " ".join(str(text or "").split())
    return s if len(s) <= limit else s[: limit - 30] + f"... [{len(s) - limit + 30} more characters]"


# ---------------------------------------------------------------------------- status / explain
def cmd_status(args: argparse.Namespace) -> int:
    from .engine.report import table
    from .engine.runner import Runner

    prepared = _prepare(args)
    runner = Runner(prepared)
    runner.plan()
    rows = []
    for sid in runner.selected:
        r = runner.records[sid]
        if r.status == "cached":
            state, why = "cached", f"key {r.key[:12]}"
        elif r.reason == "never run":
            state, why = "never run", ""
        else:
            state, why = "stale", r.reason
        rows.append([sid, r.plugin, state, why])
    _out(f"{prepared.pipeline.name} (cache {prepared.cache.root})")
    for line in table(rows, ["stage", "plugin", "state", "why"]):
        _out("  " + line)
    prepared.save_memos()
    return 0


def cmd_explain(args: argparse.Namespace) -> int:
    from .engine.report import explain_lines
    from .engine.runner import Runner

    prepared = _prepare(args)
    if args.stage not in prepared.pipeline.stages:
        from .engine.params import close_matches
        near = close_matches(args.stage, list(prepared.pipeline.stages))
        _err(f"no stage {args.stage!r} in {args.pipeline}" + (f"; did you mean {near[0]!r}?" if near else ""))
        return 2
    runner = Runner(prepared, until=args.stage)
    runner.plan()
    rec = runner.records[args.stage]
    current = runner.key_inputs(args.stage, partial=True)
    prev = runner.previous(args.stage)
    ports = {p: f"{u}.{o}" for p, (u, o) in prepared.pipeline.stages[args.stage].inputs.items()}
    for line in explain_lines(args.stage, current, prev, ports, rec.status == "cached"):
        _out(line)
    return 0


# ---------------------------------------------------------------------------- dag / plugins / show
def cmd_dag(args: argparse.Namespace) -> int:
    from .engine.report import dag_dot, dag_text

    prepared = _prepare(args)
    for line in (dag_dot if args.dot else dag_text)(prepared.pipeline):
        _out(line)
    return 0


def cmd_plugins(args: argparse.Namespace) -> int:
    from .engine.registry import Registry
    from .engine.report import plugins_text

    reg = Registry()
    if args.plugin_path:
        for msg in reg.load_paths(args.plugin_path):
            _err(msg)
    reg.discover()
    for line in plugins_text(reg, args.select):
        _out(line)
    return 0


def cmd_show(args: argparse.Namespace) -> int:
    from .engine import h5store
    from .engine.cache import Cache, MANIFEST

    target = Path(args.target)
    files: list[Path] = []
    if target.exists() and not target.is_file() and not target.is_dir():
        _err(f"show {args.target}: not a regular file or folder (a FIFO or device?); give an .h5 file, an "
             f"entry folder, a key prefix or PIPELINE.yaml STAGE")
        return 2
    if target.suffix in (".yaml", ".yml") and target.is_file():
        if not args.stage:
            _err("show PIPELINE.yaml STAGE[.OUTPUT]: name the stage")
            return 2
        from .engine.runner import Runner, prepare
        prepared = prepare(target, cache_dir=args.cache)
        sid, _, out = args.stage.partition(".")
        if sid not in prepared.pipeline.stages:
            _err(f"no stage {sid!r} in {target}; stages: {', '.join(prepared.pipeline.order)}")
            return 2
        runner = Runner(prepared, until=sid)
        runner.plan()
        rec = runner.records[sid]
        if rec.status != "cached":
            _err(f"stage {sid!r} is not cached ({rec.reason}); run `keypose-flow run {target} --until {sid}`")
            return 1
        d = Path(rec.entry_dir)
        files = [d / f"{o}.h5" for o in rec.digests if not out or o == out]
    elif target.is_file():
        files = [target]
    elif target.is_dir() and (target / MANIFEST).is_file():
        files = sorted(target.glob("*.h5"))
    else:
        cache = Cache(args.cache) if args.cache else _cache(args)
        matches = cache.find_key(args.target) if len(args.target) >= 4 else []
        if len(matches) != 1:
            _err(f"{args.target!r} is not an HDF5 file, an entry folder, a pipeline + stage, or a unique key "
                 f"prefix in {cache.root} ({len(matches)} entries match)")
            return 2
        files = sorted(matches[0].dir.glob("*.h5"))
    for f in files:
        try:
            lines = h5store.describe(str(f))
        except OSError as e:
            _err(f"show {f}: not a readable HDF5 file ({_one_line(str(e), 200)}); give an .h5 artefact, an "
                 f"entry folder, a key prefix or PIPELINE.yaml STAGE")
            return 2
        _out(f"{f}")
        for line in lines:
            _out("  " + line)
    return 0


# ---------------------------------------------------------------------------- cache
def cmd_cache(args: argparse.Namespace) -> int:
    from .engine import maintenance as mt
    from .engine.report import table

    cache = _cache(args)
    if cache.root.exists() and not cache.root.is_dir():
        _err(f"cache {args.cache_cmd}: {cache.root} is not a folder; give the cache root with --cache DIR")
        return 2
    if args.cache_cmd == "ls":
        infos = mt.list_entries(cache)
        rows = [[i.plugin, i.key[:16], mt.format_size(i.size),
                 time.strftime("%Y-%m-%d %H:%M", time.localtime(i.last_used)), i.stage_id,
                 "" if i.complete else "PARTIAL"] for i in sorted(infos, key=lambda i: -i.last_used)]
        for line in table(rows, ["plugin", "key", "size", "last used", "stage", ""]):
            _out(line)
        _out(f"{len(infos)} entries, {mt.format_size(sum(i.size for i in infos))} in {cache.root}")
        return 0
    if args.cache_cmd == "verify":
        n, bad = mt.verify_all(cache, quarantine=not args.no_quarantine)
        for info, problem in bad:
            _out(f"  BAD {info.plugin} {info.key[:16]}: {problem}")
        _out(f"verified {n} entries: {n - len(bad)} intact, {len(bad)} bad" +
             ("" if not bad or args.no_quarantine else " (quarantined; the next run recomputes them)"))
        return 1 if bad else 0
    if args.cache_cmd == "gc":
        try:
            max_size = mt.parse_size(args.max_size) if args.max_size else None
            older = mt.parse_age(args.older_than) if args.older_than else None
        except ValueError as e:
            _err(str(e))
            return 2
        if max_size is None and older is None:
            _err("cache gc: give --max-size SIZE and/or --older-than AGE (e.g. --max-size 20G --older-than 30d)")
            return 2
        r = mt.gc(cache, max_size=max_size, older_than=older, keep_runs=args.keep_runs, dry_run=args.dry_run)
        verb = "would delete" if args.dry_run else "deleted"
        for plugin, key, size in r["deleted"]:
            _out(f"  {verb} {plugin} {key[:16]} ({mt.format_size(size)})")
        _out(f"{verb} {len(r['deleted'])} entries ({mt.format_size(r['freed'])}), {r['runs_deleted']} old run "
             f"manifests, {r['quarantine_deleted']} quarantined entries; {mt.format_size(r['kept_size'])} kept, "
             f"{r['protected']} keys protected by kept runs" +
             (f"; removed {r['locks_removed']} stale locks and {r['tmp_removed']} temporary files of dead "
              f"processes" if r.get("locks_removed") or r.get("tmp_removed") else "") +
             (f"; {r['runs_quarantined']} unreadable run manifests quarantined" if r.get("runs_quarantined")
              else ""))
        return 0
    return 2


# ---------------------------------------------------------------------------- sweep
def cmd_sweep(args: argparse.Namespace) -> int:
    from .engine.sweep import SweepError, load_experiment, run_sweep, write_csv, markdown_table

    _check_output_file(args.csv, "--csv")
    exp = load_experiment(args.experiment)
    try:
        result = run_sweep(exp, cache_dir=args.cache, jobs=args.jobs, backend=args.backend,
                           scheduler=args.scheduler, verbose=args.verbose,
                           on_variant=lambda row: _out(f"  {row['variant']}: {row['status']}"
                                                       f" ({row['seconds']:.1f} s, {row['ran']} ran, "
                                                       f"{row['hit']} hit)"))
    except SweepError as e:
        _err(str(e))
        return 2
    _out("")
    for line in markdown_table(result):
        _out(line)
    csv_path = Path(args.csv) if args.csv else result.cache_root / "runs" / \
        f"sweep-{exp.name}-{time.strftime('%Y%m%dT%H%M%S')}.csv"
    write_csv(result, csv_path)
    _out("")
    _out(f"CSV: {csv_path}")
    failed = [r for r in result.rows if r["status"] != "ok"]
    for r in failed:
        _err(f"variant {r['variant']} failed: {r.get('error')}")
    return 1 if failed else 0


# ---------------------------------------------------------------------------- parser
def _add_pipeline_opts(p: argparse.ArgumentParser, overrides: bool = True) -> None:
    p.add_argument("pipeline", help="pipeline YAML file")
    if overrides:
        p.add_argument("--set", action="append", default=[], metavar="STAGE.PARAM=VALUE",
                       help="override a parameter (VALUE is YAML: 3, 0.5, true, [1, 2], 'text')")
        p.add_argument("--swap", action="append", default=[], metavar="STAGE=KIND/NAME",
                       help="use another plugin for a stage (parameters it lacks are dropped)")
    p.add_argument("--cache", metavar="DIR", help="cache root (default: the pipeline's 'cache:', "
                   "$KEYPOSE_FLOW_CACHE, or ./cache)")


def build_parser(extra_commands: bool = True) -> argparse.ArgumentParser:
    """The argument parser, with the sub-commands of :mod:`keypose_flow.commands` when asked."""
    from . import __version__

    parser = argparse.ArgumentParser(prog="keypose-flow", description="Cached plugin workflows for "
                                     "3-D motion capture from a single camera.")
    parser.add_argument("--version", action="version", version=f"keypose-flow {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("run", help="run a pipeline (cached stages are reused)")
    _add_pipeline_opts(p)
    p.add_argument("--jobs", "-j", type=_count(1, "--jobs"), default=None,
                   help="independent stages run in parallel (threads); default: the cores "
                   "($KEYPOSE_FLOW_JOBS overrides), 1: one after another")
    p.add_argument("--from", dest="from_", metavar="STAGE", help="recompute STAGE and everything downstream")
    p.add_argument("--until", metavar="STAGE", help="run only STAGE and what it needs")
    p.add_argument("--force", action="append", metavar="STAGE", help="recompute STAGE even if cached")
    p.add_argument("--dry-run", action="store_true", help="show what would run and why; run nothing")
    p.add_argument("--manifest", metavar="FILE", help="also write the run manifest JSON here")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("status", help="each stage: cached, stale (and why) or never run")
    _add_pipeline_opts(p)
    p.set_defaults(func=cmd_status)

    p = sub.add_parser("explain", help="why a stage is (not) cached: field-by-field key differences")
    _add_pipeline_opts(p)
    p.add_argument("stage")
    p.set_defaults(func=cmd_explain)

    p = sub.add_parser("dag", help="print the pipeline graph (text, or Graphviz with --dot)")
    _add_pipeline_opts(p)
    p.add_argument("--dot", action="store_true", help="Graphviz dot output")
    p.set_defaults(func=cmd_dag)

    p = sub.add_parser("plugins", help="list stage kinds, implementations and parameters")
    p.add_argument("select", nargs="?", help="KIND or KIND/NAME")
    p.add_argument("--plugin-path", action="append", default=[], help="also load plugins from this path")
    p.set_defaults(func=cmd_plugins)

    p = sub.add_parser("show", help="datasets, shapes and attributes of an artefact")
    p.add_argument("target", help="an .h5 file, an entry folder, a key prefix, or PIPELINE.yaml")
    p.add_argument("stage", nargs="?", help="STAGE[.OUTPUT] when target is a pipeline")
    p.add_argument("--cache", metavar="DIR", help="cache root")
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("cache", help="list, verify or trim the cache")
    p.add_argument("--cache", metavar="DIR", help="cache root")
    csub = p.add_subparsers(dest="cache_cmd", metavar="ACTION", required=True)
    c = csub.add_parser("ls", help="list entries (newest use first)")
    c.add_argument("--cache", metavar="DIR", default=argparse.SUPPRESS, help="cache root")
    c = csub.add_parser("verify", help="fully verify every entry; quarantine bad ones")
    c.add_argument("--cache", metavar="DIR", default=argparse.SUPPRESS, help="cache root")
    c.add_argument("--no-quarantine", action="store_true", help="report only")
    c = csub.add_parser("gc", help="delete least recently used entries not used by kept runs")
    c.add_argument("--cache", metavar="DIR", default=argparse.SUPPRESS, help="cache root")
    c.add_argument("--max-size", metavar="SIZE", help="e.g. 20G")
    c.add_argument("--older-than", metavar="AGE", help="e.g. 30d, 12h")
    c.add_argument("--keep-runs", type=_count(0, "--keep-runs"), default=1,
                   help="run manifests kept per pipeline (default 1)")
    c.add_argument("--dry-run", action="store_true")
    p.set_defaults(func=cmd_cache)

    p = sub.add_parser("sweep", help="run an experiment: variants and grids of a base pipeline")
    p.add_argument("experiment", help="experiment YAML")
    p.add_argument("--cache", metavar="DIR", help="cache root")
    p.add_argument("--jobs", "-j", type=_count(1, "--jobs"), default=1, help="variants run in parallel")
    p.add_argument("--backend", default="loky", help="joblib backend: loky (default), threading, "
                   "multiprocessing, dask or ray (the last two when installed)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="with --backend dask: the scheduler, e.g. "
                   "tcp://host:8786 (default $DASK_SCHEDULER_ADDRESS, else a local cluster)")
    p.add_argument("--csv", metavar="FILE", help="write the comparison table here (default under cache/runs/)")
    p.set_defaults(func=cmd_sweep)

    if extra_commands:
        _register_extra(sub)
    return parser


def _register_extra(sub: Any) -> None:
    try:
        from . import commands
    except Exception as e:  # noqa: BLE001
        _err(f"warning: keypose_flow.commands cannot be imported: {type(e).__name__}: {e}")
        return
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda i: i.name):
        name = f"{commands.__name__}.{info.name}"
        try:
            mod = importlib.import_module(name)
            reg = getattr(mod, "register", None)
            if reg is None:
                continue
            reg(sub)
        except Exception as e:  # noqa: BLE001 - a broken command module must not kill the CLI
            _err(f"warning: command module {name} is broken and was skipped: {type(e).__name__}: {e}")


def no_numpy_hugepages() -> None:
    """Default ``NUMPY_MADVISE_HUGEPAGE=0`` (a value the user set is kept): numpy then does not ask the
    kernel for transparent huge pages for its large arrays.

    The pipeline's large arrays are short-lived temporaries (a frame stack, a texture, a per-pixel
    intermediate): with the kernel's default ``defrag=madvise`` a huge-page request compacts memory
    synchronously at the first touch, which on a machine whose memory is fragmented (a long-running
    host, a full page cache) stalls for up to ~0.7 s per 77 MB array. Without it the first touch costs
    a little more per page but never stalls. Measured (2 shared cores, load 12-15): the synthetic
    scene of the default walking pipeline 6.9-7.3 -> 5.1-5.7 CPU s (100 frames), its ground texture
    ``scenes.textures.paving`` (1675 x 1922) 6.0-6.3 -> 1.3-2.9 CPU s; outputs identical. It takes effect
    only before numpy is first imported (and in worker processes started afterwards): the command line
    calls it first thing. (Here, not in :mod:`keypose_flow.parallel`: a module the stages import is part
    of their code fingerprints, and this changes no output.)
    """
    os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``keypose-flow``; returns the exit code."""
    from .parallel import limit_blas_threads
    limit_blas_threads()  # before numpy loads: stages and frame chunks already fill the cores
    no_numpy_hugepages()  # before numpy loads: no huge-page compaction stalls on large temporaries
    argv = list(sys.argv[1:] if argv is None else argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(extra_commands=first not in BUILTIN)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    _setup_logging(args.verbose)
    from .engine.errors import PipelineError
    from .engine.runner import is_input_error
    try:
        return int(args.func(args) or 0)
    except PipelineError as e:
        _err(str(e))
        return 2
    except KeyboardInterrupt:
        _err("interrupted")
        return 130
    except BrokenPipeError:  # e.g. `keypose-flow dag P --dot | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except Exception as e:  # noqa: BLE001 - input errors in one line; anything else is a bug, said so
        if is_input_error(e):
            _err(f"error: {_one_line(str(e))}")
            if args.verbose:
                import traceback
                _err(traceback.format_exc())
            return 2
        if args.verbose:
            raise
        _err(f"keypose-flow {args.command}: internal error: {type(e).__name__}: {_one_line(str(e), 300)}")
        _err("  this is a bug; rerun with -v for the traceback and report it")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
