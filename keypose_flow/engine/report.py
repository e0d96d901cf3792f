"""Text renderings for the CLI: DAG (text and Graphviz dot), plugin catalogue, status, explain."""
from __future__ import annotations

import dataclasses
import inspect
from typing import Any

from .keys import diff_key_inputs
from .params import param_types, type_name
from .registry import Registry
from .spec import Pipeline

__all__ = ["dag_text", "dag_dot", "plugins_text", "explain_lines", "table"]


def table(rows: list[list[str]], header: list[str] | None = None) -> list[str]:
    """Left-aligned columns separated by two spaces."""
    allrows = ([header] if header else []) + rows
    if not allrows:
        return []
    widths = [max(len(str(r[i])) for r in allrows if i < len(r)) for i in range(max(len(r) for r in allrows))]
    out = []
    for r in allrows:
        out.append("  ".join(str(c).ljust(widths[i]) for i, c in enumerate(r)).rstrip())
    if header:
        out.insert(1, "  ".join("-" * w for w in widths))
    return out


def dag_text(pl: Pipeline) -> list[str]:
    """One line per stage in topological order: id, plugin, and its inputs."""
    lines = [f"pipeline {pl.name}" + (f" ({pl.path})" if pl.path else "") + f": {len(pl.order)} stages"]
    rows = []
    for sid in pl.order:
        st = pl.stages[sid]
        ins = ", ".join(f"{p} <- {u}" + (f".{o}" if len(pl.stages[u].cls.outputs) > 1 else "")
                        for p, (u, o) in sorted(st.inputs.items()))
        rows.append([sid, st.plugin_id, ins])
    return lines + ["  " + r for r in table(rows, ["stage", "plugin", "inputs"])]


def _q(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def dag_dot(pl: Pipeline) -> list[str]:
    """Graphviz ``digraph``: nodes ``id\\nplugin``, edges labelled with the port."""
    lines = [f"digraph {_q(pl.name)} {{", "  rankdir=LR;", "  node [shape=box, fontname=Helvetica];"]
    for sid in pl.order:
        lines.append(f"  {_q(sid)} [label={_q(sid + chr(10) + pl.stages[sid].plugin_id)}];")
    for sid in pl.order:
        for port, (u, o) in sorted(pl.stages[sid].inputs.items()):
            label = port if len(pl.stages[u].cls.outputs) == 1 else f"{o} -> {port}"
            lines.append(f"  {_q(u)} -> {_q(sid)} [label={_q(label)}];")
    lines.append("}")
    return lines


def _doc_line(cls: type) -> str:
    doc = inspect.getdoc(cls) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def plugins_text(reg: Registry, select: str | None = None) -> list[str]:
    """Kinds, implementations, ports and parameters (type, default, doc), then broken plugins."""
    lines: list[str] = []
    for kind, names in reg.by_kind().items():
        if select and select != kind and not select.startswith(kind + "/"):
            continue
        lines.append(f"{kind}")
        for name in names:
            pid = f"{kind}/{name}"
            if select and "/" in select and select != pid:
                continue
            try:
                cls = reg.get(pid)
            except Exception as e:  # noqa: BLE001 - report and go on
                lines.append(f"  {name}  BROKEN: {e}")
                continue
            lines.append(f"  {name}  (v{cls.version}, {cls.__module__})  {_doc_line(cls)}")
            for port, doc in cls.inputs.items():
                opt = " (optional)" if port in cls.optional_inputs else ""
                lines.append(f"      in  {port}{opt}: {doc}")
            for port, doc in cls.outputs.items():
                lines.append(f"      out {port}: {doc}")
            hints = param_types(cls.Params)
            for f in dataclasses.fields(cls.Params):
                default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
                ch = f.metadata.get("choices")
                extra = f" (one of {', '.join(map(repr, ch))})" if ch else ""
                lines.append(f"      {f.name}: {type_name(hints.get(f.name, Any))} = {default!r}{extra}"
                             f"  -- {f.metadata.get('doc', '')}")
    if reg.broken:
        lines.append("")
        lines.append(f"broken plugins ({len(reg.broken)}):")
        for b in reg.broken:
            lines.append(f"  {b.what} [{b.origin}]: {b.error}")
    return lines


def explain_lines(sid: str, current: dict, previous: dict | None, ports: dict[str, str],
                  cached: bool) -> list[str]:
    """The field-by-field difference between the stored key inputs and today's."""
    if previous is None:
        return [f"{sid}: no previous run of this stage is recorded in the cache; it has never run",
                "  today's key inputs: " + ", ".join(f"{k}" for k in current)]
    diffs = diff_key_inputs(previous["key_inputs"], current, ports)
    head = f"{sid}: {'cached' if cached else 'not cached'}; compared with the run recorded for key " \
           f"{str(previous.get('key'))[:12]}"
    if not diffs:
        return [head, "  no differences: the key is the same" + ("" if cached else
                " (its entry was deleted, quarantined or gc'd)")]
    return [head] + [f"  {d}" for d in diffs]
