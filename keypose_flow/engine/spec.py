"""Pipeline specs: YAML (safe loader, with line numbers) -> validated, resolved DAG.

Format::

    name: walking                  # optional
    cache: ../cache                # optional, relative to this file
    plugin_paths: [my_stages/]     # optional, relative to this file
    stages:
      STAGE_ID:
        uses: KIND/NAME
        inputs: {PORT: STAGE_ID, OTHER: STAGE_ID.OUTPUT}
        params: {NAME: VALUE}

Everything is checked before anything runs, and every problem is reported with its file and line
and a fix (:class:`~keypose_flow.engine.errors.PipelineError`).

``plugin_paths``: this pipeline runs code from these folders. They are appended to ``sys.path`` (they
never shadow the library) and their modules are imported only when a stage's ``uses:`` names a plugin
the installed packages do not provide (see :mod:`~keypose_flow.engine.registry` and SECURITY.md).
The file itself is read defensively (:mod:`keypose_flow.textio`): regular files only, at most
:data:`MAX_PIPELINE_BYTES`, UTF-8, YAML aliases and nesting bounded.
"""
from __future__ import annotations

import dataclasses
import graphlib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import yaml

from .. import textio
from .errors import PipelineError, PluginValidationError, Problem
from . import yamlio
from .params import build_params, close_matches
from .registry import Registry
from .stage import port_view

__all__ = ["PipelineSpec", "StageSpec", "Pipeline", "ResolvedStage", "load_spec", "resolve",
           "parse_set", "parse_swap", "STAGE_ID_RE"]

STAGE_ID_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")
#: libyaml's parser when available (same safe constructor, same line marks, several times faster),
#: with YAML 1.2 core scalars (``07_03`` stays a string; see yamlio)
_Loader = yamlio.Loader
TOP_KEYS = ("name", "cache", "plugin_paths", "stages", "description")
STAGE_KEYS = ("uses", "inputs", "params", "doc")
#: a pipeline file larger than this is refused (bytes)
MAX_PIPELINE_BYTES = 4 << 20
#: expanded YAML nodes (aliases counted at every use) above which a pipeline is refused
MAX_PIPELINE_NODES = 100_000
#: expanded YAML scalar characters above which a pipeline is refused
MAX_PIPELINE_CHARS = 2_000_000
#: a --set VALUE longer than this is refused (characters)
MAX_SET_CHARS = 1 << 16


@dataclass
class StageSpec:
    """One stage as written (before plugin resolution)."""

    id: str
    uses: Any
    inputs: Any
    params: Any
    line: int | None = None
    key_lines: dict[str, int] = field(default_factory=dict)
    input_lines: dict[str, int] = field(default_factory=dict)
    param_lines: dict[str, int] = field(default_factory=dict)
    extra_keys: dict[str, int | None] = field(default_factory=dict)


@dataclass
class PipelineSpec:
    """A parsed pipeline file (structure only; plugins not yet resolved)."""

    path: str | None
    base_dir: str
    name: str
    cache: str | None
    plugin_paths: list[str]
    stages: dict[str, StageSpec]
    lines: dict[str, int] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)


@dataclass
class ResolvedStage:
    """A validated stage: plugin class, parameters, and its upstream connections."""

    id: str
    plugin_id: str
    cls: type
    params: Any
    inputs: dict[str, tuple[str, str]]
    line: int | None = None
    notes: list[str] = field(default_factory=list)


@dataclass
class Pipeline:
    """A validated DAG in topological order."""

    name: str
    path: str | None
    base_dir: str
    cache: str | None
    plugin_paths: list[str]
    stages: dict[str, ResolvedStage]
    order: list[str]

    def upstream(self, stage_id: str) -> set[str]:
        """Every stage ``stage_id`` depends on, transitively (excluding itself)."""
        out: set[str] = set()
        todo = [s for s, _ in self.stages[stage_id].inputs.values()]
        while todo:
            s = todo.pop()
            if s not in out:
                out.add(s)
                todo.extend(u for u, _ in self.stages[s].inputs.values())
        return out

    def downstream(self, stage_id: str) -> set[str]:
        """Every stage that depends on ``stage_id``, transitively (excluding itself)."""
        return {s for s in self.order if stage_id in self.upstream(s)}

    def consumers(self, stage_id: str) -> list[str]:
        """Stages reading an output of ``stage_id`` directly."""
        return [s for s in self.order if any(u == stage_id for u, _ in self.stages[s].inputs.values())]


# ---------------------------------------------------------------------------- YAML with lines
def _line(node: yaml.Node | None) -> int | None:
    return node.start_mark.line + 1 if node is not None and node.start_mark is not None else None


def _mapping_items(node: yaml.Node, file: str | None, problems: list[Problem], what: str
                   ) -> dict[str, tuple[int | None, yaml.Node]]:
    """Keys of a mapping node with their lines; duplicate keys become problems."""
    out: dict[str, tuple[int | None, yaml.Node]] = {}
    if not isinstance(node, yaml.MappingNode):
        return out
    for knode, vnode in node.value:
        if knode.tag == "tag:yaml.org,2002:merge":
            continue
        key = knode.value if isinstance(knode, yaml.ScalarNode) else f"<{knode.id} key>"
        if key in out:
            first = out[key][0]
            problems.append(Problem(file, _line(knode), f"duplicate {what} {key!r} (first defined on line "
                                    f"{first})", f"rename one of them; keys in a mapping must be unique"))
            continue
        out[key] = (_line(knode), vnode)
    return out


def _check_duplicates(node: yaml.Node, file: str | None, problems: list[Problem], seen: set[int]) -> None:
    if id(node) in seen:
        return
    seen.add(id(node))
    if isinstance(node, yaml.MappingNode):
        _mapping_items(node, file, problems, "key")
        for k, v in node.value:
            _check_duplicates(v, file, problems, seen)
    elif isinstance(node, yaml.SequenceNode):
        for v in node.value:
            _check_duplicates(v, file, problems, seen)


def load_spec(source: str | os.PathLike | Mapping[str, Any], base_dir: str | os.PathLike | None = None
              ) -> PipelineSpec:
    """Parse a pipeline file (or an already-loaded mapping) into a :class:`PipelineSpec`.

    Raises
    ------
    PipelineError
        For YAML syntax errors and structural problems (each with file and line).
    """
    problems: list[Problem] = []
    if isinstance(source, Mapping):
        path = None
        base = str(Path(base_dir or ".").resolve())
        data: Any = dict(source)
        root = None
    else:
        path = str(source)
        base = str(Path(base_dir).resolve()) if base_dir else str(Path(path).resolve().parent)
        try:
            text = textio.read_text(path, "pipeline file", MAX_PIPELINE_BYTES)
            docs = textio.compose_yaml(text, path, _Loader, max_nodes=MAX_PIPELINE_NODES,
                                      max_chars=MAX_PIPELINE_CHARS)
        except textio.TextInputError as e:
            raise PipelineError([Problem(path, e.line, e.message, e.fix)]) from None
        docs = [d for d in docs if d is not None]
        if not docs:
            raise PipelineError([Problem(path, 1, "the pipeline file is empty",
                                         "write a mapping with a 'stages:' key")])
        if len(docs) > 1:
            raise PipelineError([Problem(path, _line(docs[1]), "more than one YAML document ('---')",
                                         "keep one pipeline per file")])
        root = docs[0]
        _check_duplicates(root, path, problems, set())
        try:
            data = textio.construct_yaml(root, path, _Loader)
        except textio.TextInputError as e:
            raise PipelineError(problems + [Problem(path, e.line, e.message, e.fix)]) from None

    def line_of(*keys: str) -> int | None:
        node = root
        ln = None
        for k in keys:
            if node is None:
                return ln
            items = _mapping_items(node, None, [], "key")
            if k not in items:
                return ln
            ln, node = items[k]
        return ln

    if not isinstance(data, dict):
        raise PipelineError(problems + [Problem(path, _line(root), "a pipeline must be a mapping with a "
                                                "'stages:' key", "start the file with 'stages:'")])
    lines = {}
    for k in data:
        lines[str(k)] = line_of(str(k))
        if k not in TOP_KEYS:
            near = close_matches(str(k), TOP_KEYS)
            problems.append(Problem(path, line_of(str(k)), f"unknown top-level key {k!r}",
                                    f"did you mean {near[0]!r}?" if near else
                                    f"allowed keys: {', '.join(TOP_KEYS)}"))
    name = data.get("name")
    if name is None:
        name = Path(path).stem if path else "pipeline"
    elif not isinstance(name, str):
        problems.append(Problem(path, line_of("name"), "'name' must be a string", "quote the name"))
        name = str(name)
    cache = data.get("cache")
    if cache is not None and not isinstance(cache, str):
        problems.append(Problem(path, line_of("cache"), "'cache' must be a folder path (string)",
                                "write e.g. 'cache: ../cache'"))
        cache = None
    pp = data.get("plugin_paths", [])
    if isinstance(pp, str):
        pp = [pp]
    if not isinstance(pp, list) or not all(isinstance(p, str) for p in pp):
        problems.append(Problem(path, line_of("plugin_paths"), "'plugin_paths' must be a list of paths",
                                "write e.g. 'plugin_paths: [my_stages/]'"))
        pp = []
    stages_raw = data.get("stages")
    stages: dict[str, StageSpec] = {}
    if stages_raw is None:
        if "base" in data or "variants" in data:
            problems.append(Problem(path, None if root is None else _line(root), "this is an experiment "
                                    "(it has 'base:'/'variants:'), not a pipeline",
                                    f"run it with `keypose-flow sweep {path}`"))
            raise PipelineError(problems[-1:])
        problems.append(Problem(path, None if root is None else _line(root), "no 'stages:' mapping",
                                "add 'stages:' with one entry per stage: 'ID: {uses: KIND/NAME}'"))
    elif not isinstance(stages_raw, dict) or not stages_raw:
        problems.append(Problem(path, line_of("stages"), "'stages' must be a non-empty mapping of stage id "
                                "-> {uses, inputs, params}", "indent the stages under 'stages:'"))
    else:
        for sid, body in stages_raw.items():
            sline = line_of("stages", str(sid))
            sid_s = str(sid)
            if not isinstance(sid, str) or not STAGE_ID_RE.match(sid):
                problems.append(Problem(path, sline, f"stage id {sid_s!r} is not allowed",
                                        f"use letters, digits, '_' and '-', starting with a letter or '_' "
                                        f"({STAGE_ID_RE.pattern})"))
                continue
            if body is None:
                body = {}
            if not isinstance(body, dict):
                problems.append(Problem(path, sline, f"stage {sid!r} must be a mapping with 'uses:'",
                                        f"write '{sid}: {{uses: KIND/NAME}}'"))
                continue
            st = StageSpec(sid, body.get("uses"), body.get("inputs", {}), body.get("params", {}), sline)
            for k in body:
                st.key_lines[str(k)] = line_of("stages", sid, str(k)) or sline
                if k not in STAGE_KEYS:
                    st.extra_keys[str(k)] = st.key_lines[str(k)]
            if isinstance(st.inputs, dict):
                st.input_lines = {str(k): line_of("stages", sid, "inputs", str(k)) or sline for k in st.inputs}
            if isinstance(st.params, dict):
                st.param_lines = {str(k): line_of("stages", sid, "params", str(k)) or sline for k in st.params}
            stages[sid] = st
    return PipelineSpec(path, base, name, cache, list(pp), stages, lines, problems)


# ---------------------------------------------------------------------------- overrides
def parse_set(text: str) -> tuple[str, str, Any]:
    """``"STAGE.PARAM=VALUE"`` -> (stage, param, YAML-typed value).

    Raises
    ------
    ValueError
        When the text is not of that form.
    """
    if "=" not in text:
        raise ValueError(f"--set {text!r}: expected STAGE.PARAM=VALUE, e.g. --set refine.n_particles=200")
    lhs, _, rhs = text.partition("=")
    stage, dot, p = lhs.strip().partition(".")
    if not dot or not stage or not p:
        raise ValueError(f"--set {text!r}: expected STAGE.PARAM=VALUE, e.g. --set refine.n_particles=200")
    if len(rhs) > MAX_SET_CHARS:
        raise ValueError(f"--set {textio.short(text, 60)}: VALUE is {len(rhs)} characters, more than the limit "
                         f"of {MAX_SET_CHARS}")
    try:
        value = yamlio.safe_load(rhs, max_nodes=MAX_PIPELINE_NODES, max_chars=MAX_PIPELINE_CHARS) if rhs.strip() else ""
    except textio.TextInputError as e:
        raise ValueError(f"--set {textio.short(text, 60)}: VALUE is not valid: {e.message}; quote strings") from None
    return stage, p, value


def parse_swap(text: str) -> tuple[str, str]:
    """``"STAGE=KIND/NAME"`` -> (stage, plugin id)."""
    stage, eq, plugin = text.partition("=")
    if not eq or not stage.strip() or "/" not in plugin:
        raise ValueError(f"--swap {text!r}: expected STAGE=KIND/NAME, e.g. --swap refine=refiner/none")
    return stage.strip(), plugin.strip()


def _as_pairs(overrides: Iterable[Any] | Mapping[str, Any] | None, kind: str) -> list[tuple[str, Any]]:
    if not overrides:
        return []
    if isinstance(overrides, Mapping):
        return list(overrides.items())
    out = []
    for o in overrides:
        if isinstance(o, tuple):
            out.append(o)
        elif kind == "set":
            s, p, v = parse_set(o)
            out.append((f"{s}.{p}", v))
        else:
            out.append(parse_swap(o))
    return out


# ---------------------------------------------------------------------------- resolution
def resolved_uses(spec: PipelineSpec, classes: Mapping[str, type]) -> dict[str, type]:
    """The plugin class of every stage that resolved, in file order."""
    return {sid: classes[sid] for sid in spec.stages if sid in classes}


def _view_mismatch(sid: str, cls: type, port: str, up: str, ucls: type, out: str,
                   classes: Mapping[str, type]) -> tuple[str, str] | None:
    """(message, fix) when input ``port`` of ``sid`` and output ``up.out`` declare different views.

    A port declares its view with :class:`~keypose_flow.engine.stage.Port`; a producer whose view is a
    subclass of the consumer's is accepted, and so is a side that declares none.
    """
    want, have = port_view(cls.inputs[port]), port_view(ucls.outputs[out])
    if want is None or have is None or issubclass(have, want):
        return None
    offer = [f"{s}.{o}" if len(c.outputs) > 1 else s for s, c in classes.items() if s != sid
             for o, d in c.outputs.items() if port_view(d) is not None and issubclass(port_view(d), want)]
    fix = (f"connect a stage that produces a {want.__name__}: {', '.join(offer)}" if offer else
           f"add a stage that produces a {want.__name__} (see `keypose-flow plugins`) and connect it")
    return (f"stage {sid!r} ({cls.plugin_id()}): input {port!r} takes a {want.__name__} artefact, but "
            f"stage {up!r} ({ucls.plugin_id()}) output {out!r} is a {have.__name__}", fix)


def resolve(spec: PipelineSpec, registry: Registry, sets: Any = None, swaps: Any = None) -> Pipeline:
    """Validate a spec completely against the registry and apply ``--set`` / ``--swap`` overrides.

    Parameters
    ----------
    sets : list of "STAGE.PARAM=VALUE" or mapping {"STAGE.PARAM": value}, optional
    swaps : list of "STAGE=KIND/NAME" or mapping {STAGE: "KIND/NAME"}, optional

    Raises
    ------
    PipelineError
        Listing every problem (file, line, fix).
    """
    return _Resolver(spec, registry).run(sets, swaps)


class _Resolver:
    """One resolution of a spec: collects every problem (in file order) before raising.

    Steps: plugin paths, the ``--swap`` / ``--set`` overrides, the plugin class of each stage, then per
    stage its parameters and its input connections (port exists, upstream stage and output exist, the
    artefact views agree), and last the topological order.
    """

    def __init__(self, spec: PipelineSpec, registry: Registry):
        self.spec, self.registry, self.f = spec, registry, spec.path
        self.ids = list(spec.stages)
        self.problems: list[Problem] = list(spec.problems)
        self.uses: dict[str, Any] = {sid: st.uses for sid, st in spec.stages.items()}
        self.swapped: set[str] = set()
        self.extra_params: dict[str, dict[str, Any]] = {}
        self.classes: dict[str, type] = {}

    def add(self, file: str | None, line: int | None, message: str, fix: str = "") -> None:
        self.problems.append(Problem(file, line, message, fix))

    def _near_stage(self, sid: str) -> str:
        near = close_matches(sid, self.ids)
        return f"did you mean {near[0]!r}?" if near else f"stages: {', '.join(self.ids)}"

    def run(self, sets: Any, swaps: Any) -> Pipeline:
        spec = self.spec
        for msg in self.registry.load_paths(spec.plugin_paths, spec.base_dir):
            self.add(self.f, spec.lines.get("plugin_paths"), msg, "fix the path (relative to the pipeline file)")
        self.registry.discover()
        try:
            set_pairs = _as_pairs(sets, "set")
            swap_pairs = _as_pairs(swaps, "swap")
        except ValueError as e:
            raise PipelineError(self.problems + [Problem("command line", None, str(e))]) from None
        self._overrides(set_pairs, swap_pairs)
        for sid, st in spec.stages.items():
            self._plugin_class(sid, st)
        resolved: dict[str, ResolvedStage] = {}
        for sid, st in spec.stages.items():
            r = self._stage(sid, st)
            if r is not None:
                resolved[sid] = r
        order = self._order(resolved)
        return Pipeline(spec.name, spec.path, spec.base_dir, spec.cache, spec.plugin_paths, resolved, order)

    # -- overrides and plugins
    def _overrides(self, set_pairs: list[tuple[str, Any]], swap_pairs: list[tuple[str, Any]]) -> None:
        for sid, plugin in swap_pairs:
            if sid not in self.spec.stages:
                self.add("--swap", None, f"no stage {sid!r} to swap", self._near_stage(sid))
                continue
            self.uses[sid] = plugin
            self.swapped.add(sid)
        for lhs, value in set_pairs:
            sid, dot, p = str(lhs).partition(".")
            if sid not in self.spec.stages or not dot:
                self.add("--set", None, f"no stage {sid!r} for {lhs}={value!r}", self._near_stage(sid))
                continue
            self.extra_params.setdefault(sid, {})[p] = value

    def _plugin_class(self, sid: str, st: StageSpec) -> None:
        f = self.f
        for k, ln in st.extra_keys.items():
            near = close_matches(k, STAGE_KEYS)
            self.add(f, ln, f"stage {sid!r}: unknown key {k!r}",
                     f"did you mean {near[0]!r}?" if near else f"allowed: {', '.join(STAGE_KEYS)}")
        u = self.uses[sid]
        where = "--swap" if sid in self.swapped else f
        uline = None if sid in self.swapped else st.key_lines.get("uses", st.line)
        if u is None:
            self.add(f, st.line, f"stage {sid!r} has no 'uses:'", "add 'uses: KIND/NAME' (see `keypose-flow plugins`)")
            return
        if not isinstance(u, str) or u.count("/") != 1:
            self.add(where, uline, f"stage {sid!r}: 'uses: {u}' is not KIND/NAME",
                     "write e.g. 'uses: detector/chamfer'")
            return
        try:
            self.classes[sid] = self.registry.get(u)
        except KeyError:
            self.add(where, uline, f"stage {sid!r}: unknown plugin {u!r}", self.registry.explain_unknown(u))
        except PluginValidationError as e:
            self.add(where, uline, f"stage {sid!r}: {e}", "fix the plugin")

    # -- one stage
    def _stage(self, sid: str, st: StageSpec) -> ResolvedStage | None:
        f = self.f
        raw_params = st.params if st.params is not None else {}
        if not isinstance(raw_params, dict):
            self.add(f, st.key_lines.get("params", st.line), f"stage {sid!r}: 'params' must be a mapping",
                     "write 'params: {NAME: VALUE}'")
            raw_params = {}
        raw_inputs = st.inputs if st.inputs is not None else {}
        if not isinstance(raw_inputs, dict):
            self.add(f, st.key_lines.get("inputs", st.line), f"stage {sid!r}: 'inputs' must be a mapping "
                     "PORT: STAGE_ID[.OUTPUT]", "write 'inputs: {scene: source}'")
            raw_inputs = {}
        cls = self.classes.get(sid)
        if cls is None:
            return None
        notes: list[str] = []
        params = self._params(sid, st, cls, raw_params, notes)
        inputs = self._inputs(sid, st, cls, raw_inputs, notes)
        return ResolvedStage(sid, cls.plugin_id(), cls, params, inputs, st.line, notes)

    def _params(self, sid: str, st: StageSpec, cls: type, raw_params: dict, notes: list[str]) -> Any:
        """The stage's Params from the file's values and ``--set`` (``--swap`` drops unknown names)."""
        names = {fl.name for fl in dataclasses.fields(cls.Params)}
        raw = dict(raw_params)
        set_here = dict(self.extra_params.get(sid, {}))
        if sid in self.swapped:
            for k in [k for k in raw if k not in names]:
                notes.append(f"parameter {k!r} dropped by --swap ({cls.plugin_id()} has no such parameter)")
                del raw[k]
            for k in [k for k in set_here if k not in names]:
                notes.append(f"--set {sid}.{k} dropped: the swapped-in {cls.plugin_id()} has no such parameter")
                del set_here[k]
        raw.update(set_here)
        params, perr = build_params(cls.Params, raw)
        for pname, msg, fix in perr:
            bad = pname
            if bad is None:
                m = re.search(r"unknown parameter '([^']*)'", msg)
                bad = m.group(1) if m else None
            if bad in set_here:
                self.add("--set", None, f"stage {sid!r} ({cls.plugin_id()}): {msg}", fix)
            else:
                self.add(self.f, st.param_lines.get(bad or "", st.key_lines.get("params", st.line)),
                         f"stage {sid!r} ({cls.plugin_id()}): {msg}", fix)
        return params

    def _inputs(self, sid: str, st: StageSpec, cls: type, raw_inputs: dict, notes: list[str]
                ) -> dict[str, tuple[str, str]]:
        """Port -> (upstream stage, output) of every valid connection; required ports checked."""
        inputs: dict[str, tuple[str, str]] = {}
        for port, ref in raw_inputs.items():
            ln = st.input_lines.get(str(port), st.line)
            if port not in cls.inputs:
                if sid in self.swapped:
                    notes.append(f"input {port!r} dropped by --swap ({cls.plugin_id()} has no such port)")
                    continue
                near = close_matches(str(port), list(cls.inputs))
                self.add(self.f, ln, f"stage {sid!r} ({cls.plugin_id()}): unknown input port {port!r}",
                         f"did you mean {near[0]!r}?" if near else f"its ports: {', '.join(cls.inputs) or '(none)'}")
                continue
            conn = self._connection(sid, cls, str(port), ref, ln)
            if conn is not None:
                inputs[str(port)] = conn
        written = {str(k) for k in raw_inputs}
        for port in cls.inputs:
            if port not in inputs and port not in cls.optional_inputs and port not in written:
                self.add(self.f, st.key_lines.get("inputs", st.line),
                         f"stage {sid!r} ({cls.plugin_id()}): required input {port!r} is not connected",
                         f"add '{port}: STAGE_ID' under inputs ({cls.inputs[port]})")
        return inputs

    def _connection(self, sid: str, cls: type, port: str, ref: Any, ln: int | None) -> tuple[str, str] | None:
        """(upstream stage, output) that ``ref`` names for ``port``, or None (a problem was added)."""
        f = self.f
        if not isinstance(ref, str) or not ref:
            self.add(f, ln, f"stage {sid!r}: input {port!r} must name a stage (STAGE_ID or STAGE_ID.OUTPUT), "
                     f"got {ref!r}", "write e.g. 'scene: source'")
            return None
        up, dot, out = ref.partition(".")
        if up not in self.spec.stages:
            near = close_matches(up, self.ids)
            self.add(f, ln, f"stage {sid!r}: input {port!r} refers to unknown stage {up!r}",
                     f"did you mean {near[0]!r}?" if near else f"define a stage {up!r} or use one of: "
                     f"{', '.join(self.ids)}")
            return None
        ucls = self.classes.get(up)
        if ucls is None:
            return None  # its own problem was reported
        if dot and out not in ucls.outputs:
            near = close_matches(out, list(ucls.outputs))
            self.add(f, ln, f"stage {sid!r}: input {port!r}: stage {up!r} ({ucls.plugin_id()}) has no output "
                     f"{out!r}", f"did you mean {up}.{near[0]}?" if near else f"its outputs: {', '.join(ucls.outputs)}")
            return None
        if not dot:
            if len(ucls.outputs) != 1:
                self.add(f, ln, f"stage {sid!r}: input {port!r}: stage {up!r} ({ucls.plugin_id()}) has several "
                         "outputs", "name one: " + ", ".join(f"{up}.{o}" for o in ucls.outputs))
                return None
            out = next(iter(ucls.outputs))
        mismatch = _view_mismatch(sid, cls, port, up, ucls, out, resolved_uses(self.spec, self.classes))
        if mismatch:
            self.add(f, ln, *mismatch)
            return None
        return up, out

    # -- order
    def _order(self, resolved: dict[str, ResolvedStage]) -> list[str]:
        """Topological order, ties broken by position in the file; raises with every problem found."""
        graph = {sid: [u for u, _ in r.inputs.values()] for sid, r in resolved.items()}
        if not self.problems:
            try:
                list(graphlib.TopologicalSorter(graph).static_order())
            except graphlib.CycleError as e:
                cycle = list(e.args[1])
                self.add(self.f, self.spec.stages[cycle[0]].line, "the stages form a cycle: " + " -> ".join(cycle),
                         "remove one of these inputs so data flows one way")
        if self.problems:
            f = self.f
            raise PipelineError(sorted(self.problems, key=lambda q: (q.file != f, q.line is None, q.line or 0)))
        pos = {s: i for i, s in enumerate(self.spec.stages)}
        ts = graphlib.TopologicalSorter(graph)
        ts.prepare()
        order: list[str] = []
        while ts.is_active():
            ready = sorted(ts.get_ready(), key=pos.__getitem__)
            order.extend(ready)
            ts.done(*ready)
        return order
