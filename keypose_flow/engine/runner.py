"""The runner: plan, execute (topological order, independent stages in parallel), record.

Python API::

    from keypose_flow.engine import run_pipeline
    result = run_pipeline("pipelines/walking.yaml", sets=["refine.n_particles=50"], cache_dir="cache")
    result.ok, result.records["refine"].status, result.artefact("evaluate")["metrics"]
"""
from __future__ import annotations

import logging
import os
import shlex
import shutil
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from ..textio import InputError
from .arrays import close_files, is_lazy, lazy_bytes
from . import h5store
from .cache import Cache, Entry, provenance_for
from .errors import CacheError, PipelineError, Problem
from .fingerprint import Fingerprinter
from .hashing import FileDigester, digest_artefact, normalize_artefact
from .locks import debris_name
from .keys import KEY_SCHEMA, cache_key, diff_key_inputs, package_versions
from .params import close_matches, params_to_dict
from .progress import make_progress_factory
from .registry import Registry
from .spec import Pipeline, load_spec, resolve
from .stage import Context

__all__ = ["run_pipeline", "prepare", "Runner", "RunResult", "StageRecord", "Prepared", "default_cache_dir",
           "default_jobs"]

log = logging.getLogger(__name__)


def is_input_error(e: BaseException) -> bool:
    """True for bad user input (:class:`keypose_flow.textio.InputError` and errors marked
    ``input_error = True``, e.g. a bundle or mocap file): exit code 2, no traceback, no resume hint."""
    return isinstance(e, InputError) or bool(getattr(type(e), "input_error", False))


def default_jobs() -> int:
    """How many independent stages run at once by default: ``$KEYPOSE_FLOW_JOBS``, else 1 in a child
    process (a loky/multiprocessing/dask worker of ``batch`` or ``sweep``: the outer level fills the
    cores), else the cores this process may use (``os.sched_getaffinity``), at least 1.

    Stages run in threads: the heavy kernels (OpenCV, numpy) release the GIL, so two stages on two
    cores take about the wall time of the longer one. ``1`` gives the sequential order of the DAG.
    """
    env = os.environ.get("KEYPOSE_FLOW_JOBS", "").strip()
    if env:
        try:
            n = int(env)
        except ValueError:
            raise InputError(f"KEYPOSE_FLOW_JOBS={env!r} is not an integer; unset it or give e.g. 2") from None
        if n < 1:
            raise InputError(f"KEYPOSE_FLOW_JOBS={env!r} must be >= 1")
        return n
    # a child process of multiprocessing (joblib/loky, dask workers) has it imported; an interpreter that
    # never imported it is no child, and a cached rerun need not import it (issue 18)
    mp = sys.modules.get("multiprocessing")
    if mp is not None and mp.parent_process() is not None:
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def default_cache_dir(spec_cache: str | None = None, base_dir: str | None = None) -> Path:
    """``$KEYPOSE_FLOW_CACHE``, else the pipeline's ``cache:`` (relative to its file), else ``./cache``."""
    if spec_cache:
        return Path(base_dir or ".", spec_cache).resolve()
    env = os.environ.get("KEYPOSE_FLOW_CACHE")
    return Path(env).resolve() if env else Path("cache").resolve()


@dataclass
class StageRecord:
    """What happened to one stage in a run (or would happen, in a dry run / status)."""

    id: str
    plugin: str
    status: str = "pending"  # hit | ran | failed | skipped | would-run | cached | stale | never-run
    key: str | None = None
    seconds: float = 0.0
    entry_dir: str | None = None
    reason: str = ""
    error: str | None = None
    traceback: str | None = None
    diagnostics: list[dict] = field(default_factory=list)
    digests: dict[str, str] = field(default_factory=dict)
    key_inputs: dict | None = None
    notes: list[str] = field(default_factory=list)
    #: seconds ``run`` took when the entry was computed (this run or an earlier one)
    compute_seconds: float | None = None
    #: the failure is bad user input (a bundle, a file a parameter names), not a bug of the stage
    input_error: bool = False
    #: the error message alone (without the exception type)
    message: str | None = None
    #: for a stage skipped because an upstream stage failed: the failed stage(s)
    blocked_by: list[str] = field(default_factory=list)

    def as_json(self) -> dict:
        d = {"plugin": self.plugin, "status": self.status, "key": self.key, "seconds": round(self.seconds, 4),
             "compute_seconds": None if self.compute_seconds is None else round(self.compute_seconds, 4),
             "artefacts": {o: str(Path(self.entry_dir, f"{o}.h5")) for o in self.digests} if self.entry_dir
             else {}, "digests": self.digests, "diagnostics": self.diagnostics, "key_inputs": self.key_inputs}
        if self.reason:
            d["reason"] = self.reason
        if self.error:
            d["error"] = self.error
            d["input_error"] = self.input_error
        if self.blocked_by:
            d["blocked_by"] = self.blocked_by
        if self.notes:
            d["notes"] = self.notes
        return d


@dataclass
class Prepared:
    """A validated pipeline with its cache and registry, ready to plan or run."""

    pipeline: Pipeline
    cache: Cache
    registry: Registry
    fingerprinter: Fingerprinter
    files: FileDigester
    sets: list = field(default_factory=list)
    swaps: list = field(default_factory=list)

    def save_memos(self) -> None:
        if self.fingerprinter.dirty:
            self.cache.save_memo("code")
        if self.files.dirty:
            self.cache.save_memo("files")
        if self.registry.index_dirty:
            self.cache.save_memo("plugins")
        env = self.cache.memo("env")
        if env.pop("_dirty", False):
            self.cache.save_memo("env")
        self.cache.save_repaired_memos()


def _norm_overrides(x: Any) -> list:
    if not x:
        return []
    if isinstance(x, Mapping):
        return list(x.items())
    return list(x)


def prepare(pipeline: str | os.PathLike | Mapping[str, Any], *, sets: Any = None, swaps: Any = None,
            cache_dir: str | os.PathLike | None = None, registry: Registry | None = None,
            base_dir: str | os.PathLike | None = None) -> Prepared:
    """Load, validate and resolve a pipeline (raises :class:`PipelineError`, nothing runs)."""
    spec = load_spec(pipeline, base_dir)
    cache = Cache(cache_dir) if cache_dir is not None else Cache(default_cache_dir(spec.cache, spec.base_dir))
    if cache.root.exists() and not cache.root.is_dir():
        where = "--cache" if cache_dir is not None else spec.path
        raise PipelineError([Problem(where, spec.lines.get("cache") if cache_dir is None else None,
                                     f"the cache root {cache.root} exists and is not a folder",
                                     "give a folder (it is created when missing)")])
    if registry is None:
        registry = Registry(index=cache.memo("plugins"))
    resolved = resolve(spec, registry, sets, swaps)
    fp = Fingerprinter(registry.first_party, memo=cache.memo("code"))
    files = FileDigester(cache.memo("files"))
    return Prepared(resolved, cache, registry, fp, files, _norm_overrides(sets), _norm_overrides(swaps))


class _KeyChanged(Exception):
    """An upstream artefact was repaired and its digest changed: recompute this stage's key."""


class RunResult:
    """The outcome of a run: per-stage records, and access to the artefacts."""

    def __init__(self, prepared: Prepared, records: dict[str, StageRecord], *, ok: bool,
                 failed: str | None = None, resume_command: str | None = None,
                 manifest_path: Path | None = None, started: str = "", seconds: float = 0.0,
                 memory: dict | None = None, failures: list[str] | None = None):
        self.prepared = prepared
        #: every failed stage id, in topological order (``failed`` is the first)
        self.failures = list(failures if failures is not None else ([failed] if failed else []))
        self.pipeline = prepared.pipeline
        self.cache = prepared.cache
        self.records = records
        self.ok = ok
        self.failed = failed
        self.resume_command = resume_command
        self.manifest_path = manifest_path
        self.started = started
        self.seconds = seconds
        self._memory = memory or {}

    def artefact(self, stage_id: str, output: str | None = None) -> dict:
        """A stage's output artefact (from memory if it ran, else loaded and verified from the cache)."""
        rec = self.records[stage_id]
        st = self.pipeline.stages[stage_id]
        if output is None:
            if len(st.cls.outputs) != 1:
                raise ValueError(f"stage {stage_id!r} has outputs {list(st.cls.outputs)}; name one")
            output = next(iter(st.cls.outputs))
        if (stage_id, output) in self._memory:
            return self._memory[(stage_id, output)]
        if rec.entry_dir is None:
            raise KeyError(f"stage {stage_id!r} has no artefact in this run (status {rec.status})")
        entry = self.cache.lookup(rec.plugin, rec.key, touch=False)
        if entry is None:
            raise KeyError(f"the cache entry of {stage_id!r} ({rec.key}) is gone")
        return self.cache.load(entry, output)

    @property
    def input_errors_only(self) -> bool:
        """The run failed, and only because of bad input (no stage bug): the CLI's exit code 2."""
        return bool(self.failures) and all(self.records[s].input_error for s in self.failures)

    def skipped_because(self) -> dict[str, list[str]]:
        """``{failed stage: [stages skipped because of it]}``."""
        out: dict[str, list[str]] = {s: [] for s in self.failures}
        for sid in self.pipeline.order:
            rec = self.records.get(sid)
            if rec is not None and rec.status == "skipped":
                for b in rec.blocked_by:
                    out.setdefault(b, []).append(sid)
        return out

    def diagnostics(self) -> list[tuple[str, dict]]:
        """(stage id, diagnostic dict) for every diagnostic raised by the stages (run or cached)."""
        return [(sid, d) for sid in self.pipeline.order if sid in self.records
                for d in self.records[sid].diagnostics]

    def as_json(self) -> dict:
        return {"pipeline": self.pipeline.path, "name": self.pipeline.name, "started": self.started,
                "seconds": round(self.seconds, 3), "status": "ok" if self.ok else "failed",
                "failed": self.failed, "failures": self.failures, "resume": self.resume_command,
                "cache": str(self.cache.root),
                "overrides": {"set": [_override_text(o) for o in self.prepared.sets],
                              "swap": [_override_text(o) for o in self.prepared.swaps]},
                "stages": {sid: self.records[sid].as_json() for sid in self.pipeline.order if sid in self.records}}


def _override_text(o: Any) -> str:
    if isinstance(o, tuple):
        return f"{o[0]}={_yaml_scalar(o[1])}"
    return str(o)


class Runner:
    """Executes a prepared pipeline.

    Parameters
    ----------
    prepared : Prepared
    jobs : int, optional
        Independent stages run in parallel in threads; default
        :func:`default_jobs` (the cores, or ``$KEYPOSE_FLOW_JOBS``). ``1`` runs them one after another.
    force : iterable of str
        Stage ids to recompute even when cached.
    from_ : str, optional
        Recompute this stage and everything downstream.
    until : str, optional
        Run only this stage and its upstream.
    dry_run : bool
        Plan only: report what would run and why.
    on_event : callable, optional
        ``on_event(event, record)`` with event ``"start"`` / ``"done"`` / ``"wait"``.
    progress_factory : callable, optional
        Passed to each stage's :class:`Context`.
    """

    def __init__(self, prepared: Prepared, *, jobs: int | None = None, force: Iterable[str] = (),
                 from_: str | None = None, until: str | None = None, dry_run: bool = False,
                 on_event: Callable[[str, StageRecord], None] | None = None,
                 progress_factory: Callable[..., Any] | None = None):
        self.p = prepared
        self.pl = prepared.pipeline
        self.cache = prepared.cache
        self.jobs = default_jobs() if jobs is None else max(1, int(jobs))
        self.dry_run = dry_run
        self.on_event = on_event or (lambda e, r: None)
        self.progress_factory = progress_factory or make_progress_factory()
        problems = []
        for opt, sid in [("--from", from_), ("--until", until)] + [("--force", s) for s in force]:
            if sid is not None and sid not in self.pl.stages:
                near = close_matches(sid, list(self.pl.stages))
                problems.append(Problem(opt, None, f"no stage {sid!r}", f"did you mean {near[0]!r}?" if near
                                        else f"stages: {', '.join(self.pl.order)}"))
        if problems:
            raise PipelineError(problems)
        self.forced: dict[str, str] = {s: "--force" for s in force}
        if from_ is not None:
            self.forced[from_] = "--from"
            for s in self.pl.downstream(from_):
                self.forced.setdefault(s, f"downstream of --from {from_}")
        self.selected = [s for s in self.pl.order
                         if until is None or s == until or s in self.pl.upstream(until)]
        self.from_, self.until = from_, until
        self.records = {s: StageRecord(s, self.pl.stages[s].plugin_id, notes=list(self.pl.stages[s].notes))
                        for s in self.selected}
        self._lock = threading.Lock()
        self._memory: dict[tuple[str, str], dict] = {}
        self._entries: dict[str, Entry] = {}
        self._pending_consumers = {s: sum(1 for c in self.pl.consumers(s) if c in self.records)
                                   for s in self.selected}

    # ------------------------------------------------------------------ keys
    def key_inputs(self, sid: str, partial: bool = False) -> dict | None:
        """The key inputs of a stage, or None when an upstream digest is not known yet.

        With ``partial``, unknown upstream digests are replaced by a note instead (for ``explain``).
        """
        st = self.pl.stages[sid]
        inputs = {}
        for port, (up, out) in sorted(st.inputs.items()):
            d = self.records[up].digests.get(out) if up in self.records else None
            if d is None:
                if not partial:
                    return None
                d = f"unknown ({up} is not cached)"
            inputs[port] = d
        inst = st.cls()
        try:
            sources = [str(s) for s in (inst.source_files(st.params) or [])]
        except Exception as e:  # noqa: BLE001 - a stage bug, reported as the stage's failure
            if is_input_error(e) or isinstance(e, FileNotFoundError):
                raise  # the files its parameters name are missing or bad: an input error
            raise RuntimeError(f"source_files() of {st.plugin_id} failed: {type(e).__name__}: {e}") from e
        return {
            "schema": KEY_SCHEMA,
            "plugin": st.plugin_id,
            "version": st.cls.version,
            "code": self.p.fingerprinter.fingerprint(st.cls.__module__),
            "params": params_to_dict(st.params),
            "inputs": inputs,
            "packages": package_versions(self.p.cache.memo("env")),
            # by position and file name, not by absolute path: moving the data keeps the cache valid
            "sources": {f"{i}:{Path(src).name}": d
                        for i, (src, d) in enumerate(self.p.files.many(sources).items())},
        }

    def _sources(self, sid: str) -> list[str]:
        st = self.pl.stages[sid]
        return list(dict.fromkeys(str(x) for x in (st.cls().source_files(st.params) or [])))

    def previous(self, sid: str) -> dict | None:
        """The newest run record of this stage id for this pipeline file (for status/explain)."""
        path = self.pl.path and str(Path(self.pl.path).resolve())
        for _, run in self.cache.runs():
            rp = run.get("pipeline")
            if (rp and path and str(Path(rp).resolve()) == path) or (not path and run.get("name") == self.pl.name):
                rec = run.get("stages", {}).get(sid)
                if rec and rec.get("key_inputs") and rec.get("plugin") == self.pl.stages[sid].plugin_id:
                    return rec
        return None

    def why(self, sid: str, ki: dict) -> str:
        """Why a stage is not cached: the differences against its previous run, or 'never run'."""
        prev = self.previous(sid)
        if prev is None:
            return "never run"
        ports = {p: f"{u}.{o}" for p, (u, o) in self.pl.stages[sid].inputs.items()}
        diffs = diff_key_inputs(prev["key_inputs"], ki, ports)
        if not diffs:
            return "same key as the previous run, but its entry is gone (deleted, quarantined or gc'd)"
        return "; ".join(diffs[:6]) + (f"; +{len(diffs) - 6} more" if len(diffs) > 6 else "")

    # ------------------------------------------------------------------ artefacts
    def _load_input(self, up: str, out: str) -> dict:
        with self._lock:
            art = self._memory.get((up, out))
        if art is not None:
            return art
        rec = self.records[up]
        entry = self._entries.get(up)
        try:
            if entry is None:
                raise CacheError(f"no entry for {up}")
            art = normalize_artefact(self.cache.load(entry, out), f"{up}.{out}")
        except CacheError as e:
            log.warning("input %s.%s is corrupt (%s); recomputing %s", up, out, e, up)
            old = dict(rec.digests)
            self._repair(up, str(e))
            if self.records[up].digests != old:
                raise _KeyChanged(up) from None
            with self._lock:
                art = self._memory.get((up, out))
            if art is None:
                art = normalize_artefact(self.cache.load(self._entries[up], out), f"{up}.{out}")
        with self._lock:
            self._memory[(up, out)] = art
        return art

    def _repair(self, sid: str, reason: str) -> None:
        rec = self.records[sid]
        lock = self.cache.lock(rec.key, lambda: None)
        try:
            try:
                entry = self.cache.lookup(rec.plugin, rec.key, touch=False)
                if entry is not None and not self.cache.verify(entry):
                    self._entries[sid] = entry
                    return
            except CacheError:
                pass
            self.cache.quarantine(rec.plugin, rec.key, reason)
            self._compute(sid, rec.key_inputs, rec.key, status="ran")
            rec.reason = f"recomputed a corrupt entry found while loading it: {reason}"
        finally:
            lock.release()

    def _release_inputs(self, sid: str) -> None:
        with self._lock:
            for up, _ in self.pl.stages[sid].inputs.values():
                if up in self._pending_consumers:
                    self._pending_consumers[up] -= 1
                    if self._pending_consumers[up] <= 0:
                        for k in [k for k in self._memory if k[0] == up]:
                            del self._memory[k]

    # ------------------------------------------------------------------ one stage
    def _hit(self, sid: str, entry: Entry, reason: str = "") -> None:
        rec = self.records[sid]
        rec.status, rec.entry_dir = "hit", str(entry.dir)
        rec.digests = {o: v["digest"] for o, v in entry.manifest["outputs"].items()}
        rec.diagnostics = list(entry.manifest.get("diagnostics", []))
        rec.compute_seconds = entry.manifest.get("seconds")
        rec.reason = reason
        self._entries[sid] = entry

    def _safe_lookup(self, plugin: str, key: str) -> Entry | None:
        try:
            return self.cache.lookup(plugin, key)
        except CacheError:
            return None

    def _compute(self, sid: str, ki: dict, key: str, status: str = "ran") -> None:
        st = self.pl.stages[sid]
        rec = self.records[sid]
        inputs = {port: self._load_input(up, out) for port, (up, out) in st.inputs.items()}
        seed = getattr(st.params, "seed", 0)
        scratch = self.cache.tmp_dir / debris_name("scratch", key)
        ctx = Context(sid, seed if isinstance(seed, int) and not isinstance(seed, bool) else 0,
                      progress_factory=self.progress_factory, scratch_dir=str(scratch))
        self.on_event("start", rec)
        try:
            self._run_and_store(sid, st, rec, ki, key, status, inputs, ctx)
        finally:
            if scratch.exists():
                close_files(scratch)
                shutil.rmtree(scratch, ignore_errors=True)

    def _run_and_store(self, sid: str, st: Any, rec: StageRecord, ki: dict, key: str, status: str,
                       inputs: dict, ctx: Context) -> None:
        t0 = time.perf_counter()
        try:
            outputs = st.cls().run(inputs, st.params, ctx)
        finally:
            ctx.close_spools()
        del inputs
        seconds = time.perf_counter() - t0
        if not isinstance(outputs, dict):
            raise TypeError(f"{st.plugin_id}.run returned {type(outputs).__name__}; return a dict "
                            f"{{output name: artefact}} with outputs {list(st.cls.outputs)}")
        missing = set(st.cls.outputs) - set(outputs)
        extra = set(outputs) - set(st.cls.outputs)
        if missing or extra:
            raise TypeError(f"{st.plugin_id}.run returned outputs {sorted(outputs)}; it declares "
                            f"{sorted(st.cls.outputs)} (missing {sorted(missing)}, extra {sorted(extra)})")
        norm = {o: normalize_artefact(outputs[o], f"{sid}.{o}") for o in st.cls.outputs}
        digests = {o: digest_artefact(a) for o, a in norm.items()}
        diags = [{"code": d.code, "message": d.message, "details": dict(d.details)} for d in ctx.diagnostics]
        manifest = {"stage_id": sid, "key_inputs": ki, "diagnostics": diags, "seconds": seconds,
                    "key": key}
        adopt = {}
        if ctx.spool_path is not None:   # a long array written through ctx.allocate: moved, not copied
            users = [o for o, a in norm.items() if _has_lazy_in(a, ctx.spool_path)]
            if len(users) == 1 and h5store.can_adopt(norm[users[0]], ctx.spool_path):
                adopt[users[0]] = ctx.spool_path
        entry = self.cache.write(st.plugin_id, key, norm, digests, manifest, provenance_for(manifest),
                                 adopt=adopt)
        del outputs
        if self._pending_consumers.get(sid, 0) > 0:
            for o in list(norm):
                if _has_big(norm[o]):  # consumers read the stored copy in chunks, not the stage's arrays
                    norm[o] = normalize_artefact(self.cache.load(entry, o), f"{sid}.{o}")
        with self._lock:
            for o, a in norm.items():
                if self._pending_consumers.get(sid, 0) > 0:
                    self._memory[(sid, o)] = a
            self._entries[sid] = entry
        rec.status, rec.seconds, rec.entry_dir = status, seconds, str(entry.dir)
        rec.compute_seconds = seconds
        rec.digests, rec.diagnostics = digests, diags

    def _execute(self, sid: str) -> None:
        rec = self.records[sid]
        t0 = time.perf_counter()
        try:
            for _attempt in range(3):
                try:
                    self._execute_once(sid)
                    break
                except _KeyChanged as e:
                    log.info("upstream %s was repaired with a new digest; recomputing the key of %s", e, sid)
            if rec.status in ("hit",):
                rec.seconds = time.perf_counter() - t0
        except Exception as e:  # noqa: BLE001 - any stage failure is recorded and reported
            rec.status, rec.error = "failed", f"{type(e).__name__}: {e}"
            rec.message = str(e)
            rec.input_error = is_input_error(e) or (isinstance(e, FileNotFoundError) and rec.key is None)
            rec.traceback = traceback.format_exc()
            rec.seconds = time.perf_counter() - t0
        finally:
            self._release_inputs(sid)
        self.on_event("done", rec)

    def _check_sources(self, sid: str, ki: dict) -> None:
        """Raise :class:`InputError` when a file that the stage's parameters name does not exist."""
        missing = [src for src, d in zip(self._sources(sid), ki["sources"].values()) if d == "missing"]
        if missing:
            raise InputError(f"{missing[0]} does not exist (a file that the parameters of stage {sid!r} name"
                             f"{f', and {len(missing) - 1} more' if len(missing) > 1 else ''}); fix the path "
                             f"(--set {sid}.PARAM=PATH)")

    def _execute_once(self, sid: str) -> None:
        st = self.pl.stages[sid]
        rec = self.records[sid]
        ki = self.key_inputs(sid)
        assert ki is not None, f"upstream of {sid} not done"
        self._check_sources(sid, ki)
        key = cache_key(ki)
        rec.key, rec.key_inputs = key, ki
        forced = sid in self.forced
        if not forced:
            try:
                entry = self.cache.lookup(st.plugin_id, key)
                if entry is not None:
                    self._hit(sid, entry)
                    return
            except CacheError as e:
                rec.reason = f"repaired: {e}"
        res = self.cache.lock(key, (lambda: None) if forced else (lambda: self._safe_lookup(st.plugin_id, key)),
                              on_wait=lambda info: self.on_event("wait", rec))
        if isinstance(res, Entry):
            self._hit(sid, res, "computed by another run")
            return
        try:
            if not forced:
                try:
                    entry = self.cache.lookup(st.plugin_id, key)
                    if entry is not None:
                        self._hit(sid, entry, "computed by another run")
                        return
                except CacheError as e:
                    self.cache.quarantine(st.plugin_id, key, str(e))
                    rec.reason = f"recomputed a corrupt entry: {e}"
            else:
                rec.reason = self.forced[sid]
            self._compute(sid, ki, key)
        finally:
            res.release()

    # ------------------------------------------------------------------ plan / run
    def plan(self) -> dict[str, StageRecord]:
        """What would happen, without running or locking anything (for --dry-run and status)."""
        will_run: set[str] = set()
        for sid in self.selected:
            st = self.pl.stages[sid]
            rec = self.records[sid]
            ups = [u for u, _ in st.inputs.values() if u in will_run]
            if ups:
                rec.status, rec.reason = "would-run", f"upstream {', '.join(sorted(set(ups)))} will run"
                will_run.add(sid)
                continue
            try:
                ki = self.key_inputs(sid)
            except Exception as e:  # noqa: BLE001 - e.g. source_files() failing: it would fail the run
                if is_input_error(e):  # a bad bundle / missing file: status and --dry-run exit 2 as run does
                    raise
                rec.status, rec.reason = "would-run", f"cannot compute its key: {e}"
                will_run.add(sid)
                continue
            self._check_sources(sid, ki)
            key = cache_key(ki)
            rec.key, rec.key_inputs = key, ki
            if sid in self.forced:
                rec.status, rec.reason = "would-run", f"forced ({self.forced[sid]})"
                will_run.add(sid)
                continue
            try:
                entry = self.cache.lookup(st.plugin_id, key, touch=False)
            except CacheError as e:
                entry, rec.reason = None, f"corrupt entry will be quarantined: {e}"
            if entry is not None:
                self._hit(sid, entry)
                rec.status = "cached"
            else:
                rec.status = "would-run"
                rec.reason = rec.reason or self.why(sid, ki)
                will_run.add(sid)
        return self.records

    def run(self, argv_hint: dict | None = None) -> RunResult:
        """Execute (or plan, when ``dry_run``) and write the run manifest."""
        started = datetime.now(timezone.utc).isoformat(timespec="microseconds")
        t0 = time.perf_counter()
        if self.dry_run:
            self.plan()
            self.p.save_memos()
            return RunResult(self.p, self.records, ok=True, started=started,
                             seconds=time.perf_counter() - t0)
        self._sweep_debris()
        try:
            failures = self._schedule()
        finally:
            close_files(self.cache.root)  # lazily read entries: a sweep of many runs keeps no file open
        failed = failures[0] if failures else None
        for s in self.selected:
            if self.records[s].status == "pending":
                self.records[s].status = "skipped"
                self.records[s].reason = f"not run: {failed} failed" if failed else "not run"
        bugs = [s for s in failures if not self.records[s].input_error]
        resume = self.resume_command(bugs[0] if bugs else failed, argv_hint) if failed else None
        result = RunResult(self.p, self.records, ok=failed is None, failed=failed, resume_command=resume,
                           started=started, seconds=time.perf_counter() - t0, memory=dict(self._memory),
                           failures=failures)
        try:
            result.manifest_path = self.cache.write_run(result.as_json(), self.pl.name)
        except OSError as e:
            log.warning("cannot write the run manifest under %s: %s", self.cache.runs_dir, e)
        self.p.save_memos()
        return result

    def _sweep_debris(self) -> None:
        """Remove what killed processes left: stale locks and temporary files (cheap: two folders)."""
        try:
            self.cache.clean_debris()
        except OSError as e:  # a read-only cache still serves hits
            log.debug("cannot clean lock/temp debris under %s: %s", self.cache.root, e)

    def _blocked(self, s: str, deps: dict[str, list[str]]) -> list[str]:
        """The failed stages upstream of ``s`` that keep it from running (empty: it can run)."""
        causes: list[str] = []
        for u in deps[s]:
            r = self.records[u]
            if r.status == "failed":
                causes.append(u)
            elif r.status not in ("hit", "ran"):
                causes.extend(r.blocked_by or [u])
        return sorted(set(causes), key=self.selected.index)

    def _skip(self, s: str, causes: list[str]) -> None:
        rec = self.records[s]
        rec.status, rec.blocked_by = "skipped", causes
        rec.reason = f"not run: {', '.join(causes)} failed"

    def _schedule(self) -> list[str]:
        """Execute the selected stages; returns the failed stage ids (topological order).

        A failed stage does not stop the others: every stage that does not depend on it still runs;
        those that do are skipped (``blocked_by`` names the failed stage).

        With ``jobs > 1``, ``jobs`` threads take stages whose inputs are all done (the earliest in
        topological order first): a stage starts as soon as its own inputs are ready, not when a whole
        "wave" is done, and no thread ever waits for a stage that no thread is running.
        """
        deps = {s: sorted({u for u, _ in self.pl.stages[s].inputs.values() if u in self.records})
                for s in self.selected}
        failed: list[str] = []
        if self.jobs <= 1:
            for s in self.selected:
                causes = self._blocked(s, deps)
                if causes:
                    self._skip(s, causes)
                    continue
                self._execute(s)
                if self.records[s].status == "failed":
                    failed.append(s)
            return failed
        return self._schedule_threads(deps)

    def _schedule_threads(self, deps: dict[str, list[str]]) -> list[str]:
        """``jobs`` worker threads take the ready stages, earliest in topological order first."""
        import heapq
        pos = {s: i for i, s in enumerate(self.selected)}
        waiting = {s: set(deps[s]) for s in self.selected}
        consumers: dict[str, list[str]] = {s: [] for s in self.selected}
        for s in self.selected:
            for u in deps[s]:
                consumers[u].append(s)
        ready = [pos[s] for s in self.selected if not waiting[s]]
        heapq.heapify(ready)
        cond = threading.Condition()
        state = {"finished": 0, "stop": False, "error": None}
        n = len(self.selected)

        def worker() -> None:
            while True:
                with cond:
                    while not ready and state["finished"] < n and not state["stop"]:
                        cond.wait()
                    if state["stop"] or not ready:
                        return
                    s = self.selected[heapq.heappop(ready)]
                try:
                    causes = self._blocked(s, deps)
                    if causes:
                        self._skip(s, causes)
                    else:
                        self._execute(s)
                except BaseException as e:  # noqa: BLE001 - a runner bug: stop and re-raise in the caller
                    with cond:
                        state["error"], state["stop"] = e, True
                        cond.notify_all()
                    return
                with cond:
                    state["finished"] += 1
                    for c in consumers[s]:
                        waiting[c].discard(s)
                        if not waiting[c]:
                            heapq.heappush(ready, pos[c])
                    cond.notify_all()

        threads = [threading.Thread(target=worker, name=f"keypose-flow-stage-{i}", daemon=True)
                   for i in range(min(self.jobs, n))]
        for t in threads:
            t.start()
        try:
            for t in threads:
                while t.is_alive():
                    t.join(0.2)     # a timeout keeps Ctrl-C deliverable to this thread
        except BaseException:
            with cond:              # no new stage starts; running ones finish and release their locks
                state["stop"] = True
                cond.notify_all()
            raise
        if state["error"] is not None:
            raise state["error"]
        return [s for s in self.selected if self.records[s].status == "failed"]

    def resume_command(self, failed: str, hint: dict | None = None) -> str:
        """The command line that resumes the run from the failed stage."""
        parts = ["keypose-flow", "run", self.pl.path or "PIPELINE.yaml", "--from", failed]
        for o in self.p.sets:
            parts += ["--set", _override_text(o)]
        for o in self.p.swaps:
            parts += ["--swap", _override_text(o)]
        if self.until:
            parts += ["--until", self.until]
        parts += ["--cache", str(self.cache.root)]
        return " ".join(shlex.quote(str(p)) for p in parts)


def _has_lazy_in(art: dict, path: str) -> bool:
    """Whether an artefact holds a lazy array read from file ``path``."""
    for v in art.values():
        if isinstance(v, dict):
            if _has_lazy_in(v, path):
                return True
        elif is_lazy(v) and getattr(v, "path", None) == os.path.abspath(path):
            return True
    return False


def _has_big(art: dict) -> bool:
    """Whether an artefact holds a lazy array or an array stored lazily (:func:`lazy_bytes`)."""
    big = lazy_bytes()
    for v in art.values():
        if isinstance(v, dict):
            if _has_big(v):
                return True
        elif is_lazy(v) or (hasattr(v, "nbytes") and getattr(v, "ndim", 0) >= 3 and v.nbytes >= big):
            return True
    return False


def _yaml_scalar(v: Any) -> str:
    import json
    return json.dumps(v) if not isinstance(v, str) else v


def run_pipeline(pipeline: str | os.PathLike | Mapping[str, Any], *, sets: Any = None, swaps: Any = None,
                 cache_dir: str | os.PathLike | None = None, jobs: int | None = None, force: Iterable[str] = (),
                 from_: str | None = None, until: str | None = None, dry_run: bool = False,
                 registry: Registry | None = None, base_dir: str | os.PathLike | None = None,
                 on_event: Callable[[str, StageRecord], None] | None = None,
                 progress_factory: Callable[..., Any] | None = None,
                 manifest: str | os.PathLike | None = None) -> RunResult:
    """Validate and run a pipeline; the Python twin of ``keypose-flow run``.

    Parameters
    ----------
    pipeline : path or mapping
        A YAML file, or an already-loaded mapping (``base_dir`` then resolves relative paths).
    sets : list of "STAGE.PARAM=VALUE" or {"STAGE.PARAM": value}
    swaps : list of "STAGE=KIND/NAME" or {STAGE: "KIND/NAME"}
    cache_dir : path, optional
        Default: the pipeline's ``cache:``, ``$KEYPOSE_FLOW_CACHE``, or ``./cache``.
    jobs : int, optional
        Independent stages run at once (threads); default :func:`default_jobs`.
    manifest : path, optional
        Also write the run manifest JSON here.

    Returns
    -------
    RunResult

    Raises
    ------
    PipelineError
        When the pipeline or the overrides are invalid (nothing has run).
    """
    prepared = prepare(pipeline, sets=sets, swaps=swaps, cache_dir=cache_dir, registry=registry,
                       base_dir=base_dir)
    runner = Runner(prepared, jobs=jobs, force=force, from_=from_, until=until, dry_run=dry_run,
                    on_event=on_event, progress_factory=progress_factory)
    result = runner.run()
    if manifest is not None and not dry_run:
        from .cache import atomic_write_text
        import json
        Path(manifest).parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(manifest), json.dumps(result.as_json(), indent=1, sort_keys=True, default=str))
    return result
