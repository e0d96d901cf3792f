"""The bad-input corpus: pipelines, overrides, command-line arguments, bundles, mocap files and a
tampered cache, each run through the real command line (in-process) and checked to end cleanly.

Clean means: the expected exit code (2 for bad input; 0 where the program must heal and say so with
a named warning), the expected fragments in the output, no traceback, no "internal error", a bounded
output, no hang (each case has a 30 s alarm), and nothing cached by a bad run.

Run every case with one command::

    python tests/engine/bad_inputs/corpus.py          # prints a tally, exit 1 when a case is not clean
    python -m pytest tests/engine/test_corpus.py -q   # the same cases as tests

Cases are built by the generators below; the files of ``tests/engine/bad_yaml/`` (each with its
``# expect:`` lines) are part of the corpus too.
"""
from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import re
import shutil
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

HERE = Path(__file__).resolve().parent
ENGINE_TESTS = HERE.parent
BAD_YAML = ENGINE_TESTS / "bad_yaml"
TOY_PKG = ENGINE_TESTS / "toys" / "kf_toys"
MAX_OUTPUT = 12000

Setup = Callable[[Path], None]


@dataclass
class Case:
    """One bad input.

    Attributes
    ----------
    name : str
        ``group/what``.
    argv : list of str
        Command line after ``keypose-flow``; ``{t}`` is replaced by the case's folder.
    setup : callable, optional
        Writes the case's files into its folder.
    code : int
        Expected exit code.
    frags : tuple of str
        Each must appear in stdout + stderr + warnings logged (case-insensitive).
    entry_points : bool
        Discover the installed plugins (bundles need ``source/video``); else only ``plugin_paths``.
    max_entries : int or None
        Complete cache entries allowed in ``{t}/cache`` afterwards (None: not checked).
    after : callable, optional
        ``after(folder) -> problem or None``: an extra check once the command returned.
    """

    name: str
    argv: list[str]
    setup: Setup | None = None
    code: int = 2
    frags: tuple[str, ...] = ()
    entry_points: bool = False
    max_entries: int | None = 0
    after: Callable[[Path], str | None] | None = None


@dataclass
class Outcome:
    case: Case
    code: int | None
    output: str
    seconds: float
    problems: list[str] = field(default_factory=list)

    @property
    def clean(self) -> bool:
        return not self.problems


# ---------------------------------------------------------------------------- helpers
def _yaml(stages: dict, **top) -> str:
    import yaml
    doc = {"plugin_paths": [str(TOY_PKG)], **top, "stages": stages}
    return yaml.safe_dump(doc, sort_keys=False)


CHAIN = {"src": {"uses": "toy/source", "params": {"n": 4}},
         "scale": {"uses": "toy/scale", "inputs": {"x": "src"}},
         "ev": {"uses": "toy/evaluate", "inputs": {"x": "scale"}}}


def _write(name: str, data: str | bytes) -> Setup:
    def setup(t: Path) -> None:
        p = t / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data, encoding="utf-8")
    return setup


def _chain(t: Path) -> None:
    (t / "p.yaml").write_text(_yaml(CHAIN))


def _both(*setups: Setup) -> Setup:
    def setup(t: Path) -> None:
        for s in setups:
            s(t)
    return setup


def _entries(cache: Path) -> list[Path]:
    return [m.parent for m in cache.glob("*__*/*/*/manifest.json")]


def _bomb(levels: int = 9, width: int = 9, item: str = "lol") -> tuple[str, str]:
    """(anchors text, the alias of the top level) of a 'billion laughs' document."""
    lines = [f"x0: &x0 [{', '.join([item] * width)}]"]
    for i in range(1, levels):
        lines.append(f"x{i}: &x{i} [{', '.join([f'*x{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n", f"*x{levels - 1}"


def _set_bomb() -> str:
    parts = ["&a0 [" + ",".join(["1"] * 10) + "]"]
    for i in range(1, 6):
        parts.append(f"&a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]")
    return "[" + ", ".join(parts) + "]"


# ---------------------------------------------------------------------------- pipeline files
def bad_yaml_cases() -> list[Case]:
    """The committed corpus files, each with its ``# expect:`` fragments, through ``run``."""
    out = []
    for p in sorted(BAD_YAML.glob("*.yaml")):
        text = p.read_text()
        frags = tuple(f.split(": ", 1)[-1] if f.startswith(p.name) else f
                      for f in re.findall(r"^# expect: (.*)$", text, flags=re.M))
        out.append(Case(f"bad_yaml/{p.stem}", ["run", str(p), "--cache", "{t}/cache"], frags=frags))
    return out


def encoding_cases() -> list[Case]:
    ok = "plugin_paths: [" + str(TOY_PKG) + "]\nstages:\n  src: {uses: toy/source, params: {label: café}}\n"
    variants = {
        "latin1": (ok.encode("latin-1"), "Latin-1"),
        "cp1252": (ok.replace("café", "caf\u20ac").encode("cp1252"), "not UTF-8"),
        "utf16le_bom": (ok.encode("utf-16"), "UTF-16"),
        "utf16be_bom": (b"\xfe\xff" + ok.encode("utf-16-be"), "UTF-16"),
        "utf16le_nobom": (ok.encode("utf-16-le"), "UTF-16"),
        "utf32": (ok.encode("utf-32"), "UTF-32"),
        "binary_random": (np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes(), "binary"),
        "nul_bytes": (ok.encode()[:20] + b"\x00\x00" + ok.encode()[20:], "binary"),
        "gzip": (b"\x1f\x8b\x08\x00" + bytes(200), "binary"),
        "png": (b"\x89PNG\r\n\x1a\n" + bytes(100), "binary"),
        "elf": (b"\x7fELF\x02\x01\x01" + bytes(300), "binary"),
        "truncated_utf8": (ok.encode()[:-2] + b"\xc3", "not UTF-8"),
        "overlong_utf8": (b"name: \xc0\xaf\n" + ok.encode(), "not UTF-8"),
        "surrogate_utf8": (b"name: \xed\xa0\x80\n" + ok.encode(), "not UTF-8"),
        "control_chars": (b"name: a\x01\x02\x03\x04\x05\x06\x07\x08b\n" + ok.encode(), "binary"),
        "lone_cr": (ok.replace("\n", "\r").encode() + b"\x0b\x0c" * 5, "binary"),
        "bell_in_value": (b"name: \"a\x07b\"\n" + ok.encode(), "control characters"),
    }
    out = []
    for what, (data, frag) in variants.items():
        for cmd in ("run", "dag", "status"):
            if cmd != "run" and what not in ("latin1", "utf16le_bom", "binary_random"):
                continue
            extra = ["--dry-run"] if cmd == "run" and what == "utf32" else []
            out.append(Case(f"encoding/{what}/{cmd}", [cmd, "{t}/p.yaml", "--cache", "{t}/cache", *extra],
                            _write("p.yaml", data), frags=(frag,)))
    out.append(Case("encoding/utf8_bom_ok", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
                    _write("p.yaml", b"\xef\xbb\xbf" + ok.encode()), code=0, max_entries=None))
    return out


def special_file_cases() -> list[Case]:
    def fifo(t: Path) -> None:
        os.mkfifo(t / "p.yaml")

    def symlink_to_fifo(t: Path) -> None:
        os.mkfifo(t / "f")
        os.symlink(t / "f", t / "p.yaml")

    def big(t: Path) -> None:
        with open(t / "p.yaml", "w") as f:
            f.write("# padding\n" * 500_000)
            f.write("stages: {a: {uses: toy/source}}\n")

    def folder(t: Path) -> None:
        (t / "p.yaml").mkdir()

    def unreadable(t: Path) -> None:
        (t / "p.yaml").write_text("stages: {}\n")
        os.chmod(t / "p.yaml", 0)

    out = []
    for cmd in ("run", "dag", "status", "explain"):
        extra = ["src"] if cmd == "explain" else []
        out += [Case(f"special/fifo/{cmd}", [cmd, "{t}/p.yaml", *extra, "--cache", "{t}/cache"], fifo,
                     frags=("FIFO",)),
                Case(f"special/dev_zero/{cmd}", [cmd, "/dev/zero", *extra, "--cache", "{t}/cache"],
                     frags=("device",))]
    out += [
        Case("special/dev_null", ["run", "/dev/null", "--cache", "{t}/cache"], frags=("device",)),
        Case("special/dev_urandom", ["dag", "/dev/urandom"], frags=("device",)),
        Case("special/proc_self_mem", ["dag", "/proc/self/mem"], frags=("pipeline file",)),
        Case("special/symlink_to_fifo", ["run", "{t}/p.yaml", "--cache", "{t}/cache"], symlink_to_fifo,
             frags=("FIFO",)),
        Case("special/too_large", ["run", "{t}/p.yaml", "--cache", "{t}/cache"], big, frags=("limit",)),
        Case("special/folder", ["run", "{t}/p.yaml", "--cache", "{t}/cache"], folder, frags=("folder",)),
        Case("special/missing", ["run", "{t}/nope.yaml", "--cache", "{t}/cache"], frags=("does not exist",)),
        Case("special/empty", ["run", "{t}/p.yaml", "--cache", "{t}/cache"], _write("p.yaml", ""),
             frags=("empty",)),
        Case("special/whitespace", ["run", "{t}/p.yaml"], _write("p.yaml", "\n\n   \n\t\n"),
             frags=("pipeline",)),
        Case("special/comments_only", ["run", "{t}/p.yaml"], _write("p.yaml", "# nothing\n# here\n"),
             frags=("empty",)),
        Case("special/doc_marker_only", ["run", "{t}/p.yaml"], _write("p.yaml", "---\n...\n"), frags=("mapping",)),
    ]
    if os.geteuid() != 0:
        out.append(Case("special/unreadable", ["run", "{t}/p.yaml"], unreadable, frags=("cannot read",)))
    return out


def bomb_cases() -> list[Case]:
    anchors, top = _bomb()
    toy = f"plugin_paths: [{TOY_PKG}]\n"
    wide, wtop = _bomb(levels=4, width=200)
    deep = "stages:\n  a: {uses: toy/source, params: {label: " + "[" * 5000 + "]" * 5000 + "}}\n"
    return [
        Case("bomb/name", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
             _write("p.yaml", anchors + toy + f"name: {top}\nstages: {{s: {{uses: toy/source}}}}\n"),
             frags=("billion laughs",)),
        Case("bomb/str_param", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
             _write("p.yaml", anchors + toy + f"stages: {{s: {{uses: toy/source, params: {{label: {top}}}}}}}\n"),
             frags=("billion laughs",)),
        Case("bomb/list_str_param", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
             _write("p.yaml", anchors + toy + f"stages: {{s: {{uses: toy/reader, params: {{tags: {top}}}}}}}\n"),
             frags=("billion laughs",)),
        Case("bomb/stages", ["dag", "{t}/p.yaml"], _write("p.yaml", anchors + toy + f"stages: {top}\n"),
             frags=("billion laughs",)),
        Case("bomb/wide_dag", ["dag", "{t}/p.yaml"], _write("p.yaml", wide + toy + f"description: {wtop}\n"
                                                          "stages: {s: {uses: toy/source}}\n"),
             frags=("billion laughs",)),
        Case("bomb/dry_run", ["run", "{t}/p.yaml", "--dry-run"],
             _write("p.yaml", anchors + toy + f"name: {top}\nstages: {{s: {{uses: toy/source}}}}\n"),
             frags=("billion laughs",)),
        Case("bomb/status", ["status", "{t}/p.yaml"],
             _write("p.yaml", anchors + toy + f"name: {top}\nstages: {{s: {{uses: toy/source}}}}\n"),
             frags=("billion laughs",)),
        Case("bomb/long_string_alias", ["dag", "{t}/p.yaml"],
             _write("p.yaml", "s: &s " + "x" * 100_000 + "\nl: &l [" + ", ".join(["*s"] * 40) + "]\n" + toy +
                    "description: [" + ", ".join(["*l"] * 40) + "]\nstages: {a: {uses: toy/source}}\n"),
             frags=("characters",)),
        Case("bomb/recursive_alias", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "stages: &s {a: {uses: toy/source, params: {label: *s}}}\n"),
             frags=("recursive",)),
        Case("bomb/recursive_merge", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "x: &x {<<: *x}\nstages: {a: {uses: toy/source}}\n"), frags=("YAML",)),
        Case("bomb/deep_nesting", ["dag", "{t}/p.yaml"], _write("p.yaml", toy + deep), frags=("nest",)),
        Case("bomb/deep_mapping", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "stages: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n"), frags=("nest",)),
        Case("bomb/set_value", ["run", "{t}/p.yaml", "--set", "src.label=" + _set_bomb()], _chain,
             frags=("billion laughs",)),
        Case("bomb/set_list_str", ["dag", "{t}/p.yaml", "--set", "r.tags=" + _set_bomb()],
             _write("p.yaml", _yaml({"r": {"uses": "toy/reader"}})), frags=("billion laughs",)),
        Case("bomb/set_huge_list", ["dag", "{t}/p.yaml", "--set", "r.tags=[" + ",".join(["7"] * 30000) + "]"],
             _write("p.yaml", _yaml({"r": {"uses": "toy/reader"}})), frags=("expected a string",)),
        Case("bomb/set_too_long", ["dag", "{t}/p.yaml", "--set", "src.label=" + "x" * 200_000], _chain,
             frags=("limit",)),
        Case("bomb/huge_int", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "stages: {a: {uses: toy/source, params: {n: " + "9" * 5000 + "}}}\n"),
             frags=("cannot be read",)),
        Case("bomb/many_stages_unknown", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "stages:\n" + "".join(f"  s{i}: {{uses: toy/nope{i}}}\n" for i in range(500))),
             frags=("more problems",)),
        Case("bomb/huge_repr_in_message", ["dag", "{t}/p.yaml"],
             _write("p.yaml", toy + "stages: {a: {uses: toy/source, params: {n: [" + ",".join(["123456"] * 50000)
                    + "]}}}\n"), frags=("expected an integer",)),
    ]


def structure_cases() -> list[Case]:
    """Pipelines that parse but are wrong (beyond the committed bad_yaml files)."""
    toy = f"plugin_paths: [{TOY_PKG}]\n"
    texts = {
        "top_list": ("- a\n- b\n", "mapping"),
        "top_int": ("42\n", "mapping"),
        "top_str": ("just text\n", "mapping"),
        "top_null": ("null\n", "mapping"),
        "stages_list": (toy + "stages: [a, b]\n", "non-empty mapping"),
        "stages_str": (toy + "stages: text\n", "non-empty mapping"),
        "stages_empty": (toy + "stages: {}\n", "non-empty mapping"),
        "stage_body_list": (toy + "stages: {a: [1]}\n", "must be a mapping"),
        "stage_body_int": (toy + "stages: {a: 3}\n", "must be a mapping"),
        "uses_list": (toy + "stages: {a: {uses: [toy, source]}}\n", "not KIND/NAME"),
        "uses_int": (toy + "stages: {a: {uses: 5}}\n", "not KIND/NAME"),
        "uses_two_slashes": (toy + "stages: {a: {uses: toy/source/x}}\n", "not KIND/NAME"),
        "uses_empty": (toy + "stages: {a: {uses: ''}}\n", "not KIND/NAME"),
        "uses_path_traversal": (toy + "stages: {a: {uses: ../x}}\n", "unknown plugin"),
        "inputs_list": (toy + "stages: {a: {uses: toy/source}, b: {uses: toy/scale, inputs: [a]}}\n",
                        "'inputs' must be a mapping"),
        "input_ref_int": (toy + "stages: {a: {uses: toy/source}, b: {uses: toy/scale, inputs: {x: 3}}}\n",
                          "must name a stage"),
        "input_ref_list": (toy + "stages: {a: {uses: toy/source}, b: {uses: toy/scale, inputs: {x: [a]}}}\n",
                           "must name a stage"),
        "input_self": (toy + "stages: {b: {uses: toy/scale, inputs: {x: b}}}\n", "cycle"),
        "input_bad_output": (toy + "stages: {a: {uses: toy/source}, b: {uses: toy/scale, inputs: {x: a.nope}}}\n",
                             "has no output"),
        "params_list": (toy + "stages: {a: {uses: toy/source, params: [1]}}\n", "'params' must be a mapping"),
        "params_str": (toy + "stages: {a: {uses: toy/source, params: n=3}}\n", "'params' must be a mapping"),
        "param_int_as_str": (toy + "stages: {a: {uses: toy/source, params: {n: '3'}}}\n", "expected an integer"),
        "param_int_as_bool": (toy + "stages: {a: {uses: toy/source, params: {n: true}}}\n", "expected an integer"),
        "param_int_as_list": (toy + "stages: {a: {uses: toy/source, params: {n: [3]}}}\n", "expected an integer"),
        "param_float_as_str": (toy + "stages: {a: {uses: toy/source, params: {value: abc}}}\n", "expected a number"),
        "param_float_as_dict": (toy + "stages: {a: {uses: toy/source, params: {value: {x: 1}}}}\n",
                                "expected a number"),
        "param_str_as_int": (toy + "stages: {a: {uses: toy/source, params: {label: 3}}}\n", "expected a string"),
        "param_str_as_list": (toy + "stages: {a: {uses: toy/source, params: {label: [a]}}}\n", "expected a string"),
        "param_literal_bad": (toy + "stages: {a: {uses: toy/source, params: {mode: zeros}}}\n", "expected one of"),
        "param_list_as_str": (toy + "stages: {a: {uses: toy/reader, params: {tags: abc}}}\n", "expected a list"),
        "param_list_of_dict": (toy + "stages: {a: {uses: toy/reader, params: {tags: [{a: 1}]}}}\n",
                               "expected a string"),
        "param_optional_str": (toy + "stages: {a: {uses: toy/reader, params: {factor: x}}}\n", "expected"),
        "param_timestamp": (toy + "stages: {a: {uses: toy/source, params: {label: 2001-12-14}}}\n",
                            "expected a string"),
        "param_binary_tag": (toy + "stages: {a: {uses: toy/source, params: {label: !!binary aGVsbG8=}}}\n",
                             "expected a string"),
        "param_null_int": (toy + "stages: {a: {uses: toy/source, params: {n: null}}}\n", "expected an integer"),
        "param_nan_int": (toy + "stages: {a: {uses: toy/source, params: {n: .nan}}}\n", "expected an integer"),
        "param_key_int": (toy + "stages: {a: {uses: toy/source, params: {1: 2}}}\n", "unknown parameter"),
        "param_key_list": (toy + "stages: {a: {uses: toy/source, params: {? [1]: 2}}}\n", "unhashable"),
        "set_tag": (toy + "stages: {a: !!set {uses: toy/source}}\n", "stage"),
        "python_object": (toy + "stages: {a: !!python/object:os.system {uses: toy/source}}\n", "YAML"),
        "python_name": (toy + "stages: {a: {uses: !!python/name:os.system}}\n", "YAML"),
        "custom_tag": (toy + "stages: {a: !mytag {uses: toy/source}}\n", "YAML"),
        "undefined_alias": (toy + "stages: {a: *nope}\n", "YAML"),
        "duplicate_anchor_use": (toy + "stages: {a: &a {uses: toy/source}, b: *a, c: &a {uses: toy/nope}}\n",
                                 "duplicate anchor"),
        "tab_indent": (toy + "stages:\n\ta: {uses: toy/source}\n", "syntax"),
        "unclosed_bracket": (toy + "stages: {a: {uses: toy/source}\n", "syntax"),
        "unclosed_quote": (toy + "stages: {a: {uses: 'toy/source}}\n", "syntax"),
        "name_list": (toy + "name: [a, b]\nstages: {a: {uses: toy/source}}\n", "'name' must be a string"),
        "cache_list": (toy + "cache: [a]\nstages: {a: {uses: toy/source}}\n", "'cache' must be a folder"),
        "cache_int": (toy + "cache: 3\nstages: {a: {uses: toy/source}}\n", "'cache' must be a folder"),
        "plugin_paths_int": ("plugin_paths: 3\nstages: {a: {uses: toy/source}}\n", "'plugin_paths' must be"),
        "plugin_paths_dict": ("plugin_paths: {a: 1}\nstages: {a: {uses: toy/source}}\n", "'plugin_paths' must be"),
        "plugin_paths_missing": ("plugin_paths: [/no/such/dir]\nstages: {a: {uses: toy/source}}\n",
                                 "does not exist"),
        "plugin_paths_not_py": ("plugin_paths: [/etc/hostname]\nstages: {a: {uses: toy/source}}\n", "not a .py"),
        "plugin_paths_device": ("plugin_paths: [/dev/null]\nstages: {a: {uses: toy/source}}\n", "plugin path"),
        "stage_id_traversal": (toy + "stages: {'../../x': {uses: toy/source}}\n", "not allowed"),
        "stage_id_slash": (toy + "stages: {'a/b': {uses: toy/source}}\n", "not allowed"),
        "stage_id_int": (toy + "stages: {1: {uses: toy/source}}\n", "not allowed"),
        "stage_id_space": (toy + "stages: {'a b': {uses: toy/source}}\n", "not allowed"),
        "stage_id_unicode": (toy + "stages: {'ścieżka': {uses: toy/source}}\n", "not allowed"),
        "stage_id_empty": (toy + "stages: {'': {uses: toy/source}}\n", "not allowed"),
        "stage_id_null": (toy + "stages: {null: {uses: toy/source}}\n", "not allowed"),
        "experiment_as_pipeline": ("base: x.yaml\nvariants: {a: {}}\n", "experiment"),
        "unknown_kind_typo": (toy + "stages: {a: {uses: toi/source}}\n", "unknown plugin"),
    }
    out = []
    for what, (text, frag) in texts.items():
        out.append(Case(f"structure/{what}", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
                        _write("p.yaml", text), frags=(frag,)))
    return out


def override_cases() -> list[Case]:
    base = ["run", "{t}/p.yaml", "--cache", "{t}/cache"]
    sets = {
        "no_equals": ("src.n", "expected STAGE.PARAM=VALUE"),
        "no_dot": ("src=3", "expected STAGE.PARAM=VALUE"),
        "empty_stage": (".n=3", "expected STAGE.PARAM=VALUE"),
        "unknown_stage": ("srx.n=3", "did you mean 'src'"),
        "unknown_param": ("src.nn=3", "unknown parameter"),
        "bad_yaml": ("src.n=[1,", "not valid"),
        "wrong_type": ("src.n=abc", "expected an integer"),
        "float_for_int": ("src.n=4.0", "expected an integer"),
        "bool_for_int": ("src.n=true", "expected an integer"),
        "literal": ("src.mode=zeros", "expected one of"),
        "two_docs": ("src.label=a\n---\nb", "not valid"),
        "python_tag": ("src.label=!!python/object/apply:os.system [echo]", "not valid"),
        "alias_undefined": ("src.label=*x", "not valid"),
        "tab": ("src.label=\t- a", "not valid"),
        "nested_dict": ("src.n={a: {b: 1}}", "expected an integer"),
    }
    out = [Case(f"override/set_{k}", base + ["--set", v], _chain, frags=(f,)) for k, (v, f) in sets.items()]
    swaps = {"no_equals": ("src", "expected STAGE=KIND/NAME"), "no_slash": ("src=toy", "expected STAGE=KIND/NAME"),
             "unknown_stage": ("srx=toy/source", "no stage 'srx'"), "unknown_plugin": ("src=toy/nope",
                                                                                     "unknown plugin"),
             "ports_missing": ("src=toy/scale", "is not connected"), "empty": ("=", "expected STAGE=KIND/NAME")}
    out += [Case(f"override/swap_{k}", base + ["--swap", v], _chain, frags=(f,)) for k, (v, f) in swaps.items()]
    for opt in ("--from", "--until", "--force"):
        out.append(Case(f"override/{opt[2:]}_unknown", base + [opt, "scal"], _chain, frags=("did you mean 'scale'",)))
        out.append(Case(f"override/{opt[2:]}_empty", base + [opt, ""], _chain, frags=("no stage",)))
    out += [
        Case("override/jobs_zero", base + ["--jobs", "0"], _chain, frags=("--jobs must be >= 1",)),
        Case("override/jobs_negative", base + ["--jobs", "-3"], _chain, frags=("--jobs",)),
        Case("override/jobs_text", base + ["--jobs", "many"], _chain, frags=("--jobs must be an integer",)),
        Case("override/explain_unknown_stage", ["explain", "{t}/p.yaml", "scal", "--cache", "{t}/cache"], _chain,
             frags=("did you mean 'scale'",)),
        Case("override/manifest_is_dir", base + ["--manifest", "{t}"], _chain, frags=("is a folder",)),
        Case("override/manifest_under_file", base + ["--manifest", "{t}/p.yaml/x.json"], _chain,
             frags=("cannot create",)),
        Case("override/manifest_dev", base + ["--manifest", "/dev/null/x.json"], _chain, frags=("--manifest",)),
        Case("override/unknown_option", base + ["--sett", "a.b=1"], _chain, frags=("unrecognized",)),
        Case("override/no_pipeline", ["run"], frags=("required",)),
        Case("override/unknown_command", ["runn", "x.yaml"], frags=("invalid choice",)),
    ]
    return out


def cli_cases() -> list[Case]:
    def h5(t: Path) -> None:
        (t / "a.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(64))

    def cache_file(t: Path) -> None:
        (t / "cachefile").write_text("not a folder")

    out = [
        Case("cli/show_text_file", ["show", "/etc/hostname"], frags=("not a readable HDF5 file",)),
        Case("cli/show_binary", ["show", "{t}/a.bin"], _write("a.bin", bytes(range(256))), frags=("HDF5",)),
        Case("cli/show_truncated_h5", ["show", "{t}/a.h5"], h5, frags=("HDF5",)),
        Case("cli/show_missing", ["show", "{t}/nope.h5", "--cache", "{t}/cache"], frags=("is not an HDF5 file",)),
        Case("cli/show_dev_zero", ["show", "/dev/zero"], frags=("not a regular file",)),
        Case("cli/show_pipeline_no_stage", ["show", "{t}/p.yaml"], _chain, frags=("name the stage",)),
        Case("cli/show_pipeline_unknown_stage", ["show", "{t}/p.yaml", "nope", "--cache", "{t}/cache"], _chain,
             frags=("no stage 'nope'",)),
        Case("cli/show_pipeline_bad", ["show", "{t}/p.yaml", "a"], _write("p.yaml", b"\xff\xfe\x00"),
             frags=("UTF-16",)),
        Case("cli/show_short_prefix", ["show", "ab", "--cache", "{t}/cache"], frags=("not an HDF5 file",)),
        Case("cli/gc_keep_runs_negative", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "1G",
                                           "--keep-runs", "-1"], frags=("--keep-runs must be >= 0",)),
        Case("cli/gc_keep_runs_text", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "1G", "--keep-runs",
                                       "x"], frags=("--keep-runs",)),
        Case("cli/gc_bad_size", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "lots"], frags=("size",)),
        Case("cli/gc_bad_age", ["cache", "--cache", "{t}/cache", "gc", "--older-than", "10y"], frags=("age",)),
        Case("cli/gc_negative_size", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "-5G"], frags=("size",)),
        Case("cli/gc_nothing", ["cache", "--cache", "{t}/cache", "gc"], frags=("--max-size",)),
        Case("cli/cache_root_is_file_ls", ["cache", "--cache", "{t}/cachefile", "ls"], cache_file,
             frags=("not a folder",)),
        Case("cli/cache_root_is_file_verify", ["cache", "--cache", "{t}/cachefile", "verify"], cache_file,
             frags=("not a folder",)),
        Case("cli/cache_root_is_file_gc", ["cache", "--cache", "{t}/cachefile", "gc", "--max-size", "1G"],
             cache_file, frags=("not a folder",)),
        Case("cli/cache_root_is_file_run", ["run", "{t}/p.yaml", "--cache", "{t}/cachefile"],
             _both(_chain, cache_file), frags=("not a folder",)),
        Case("cli/plugins_bad_path", ["plugins", "--plugin-path", "/no/such/dir"], code=0,
             frags=("does not exist",), max_entries=None),
    ]
    return out


def experiment_cases() -> list[Case]:
    def exp(text: str) -> Setup:
        return _both(_chain, _write("e.yaml", text))
    cases = {
        "name_traversal": ("name: ../../x\nbase: p.yaml\n", "experiment name"),
        "name_slash": ("name: a/b\nbase: p.yaml\n", "experiment name"),
        "name_list": ("name: [a]\nbase: p.yaml\n", "experiment name"),
        "base_missing": ("base: nope.yaml\n", "not found"),
        "base_int": ("base: 3\n", "missing 'base:'"),
        "not_mapping": ("[1, 2]\n", "must be a mapping"),
        "latin1": ("name: caf\xe9\nbase: p.yaml\n".encode("latin-1"), "not UTF-8"),
        "bomb": (_bomb()[0] + f"name: x\nbase: p.yaml\ndescription: {_bomb()[1]}\n", "billion laughs"),
        "grid_not_list": ("base: p.yaml\ngrid: {src.n: 3}\n", "'grid' must map"),
        "variants_int": ("base: p.yaml\nvariants: 3\n", "'variants' must be a mapping"),
        "variant_bad_set": ("base: p.yaml\nvariants: {a: {set: {src.nn: 3}}}\n", "unknown parameter"),
        "metrics_bad": ("base: p.yaml\nmetrics: [a]\n", "'metrics' must be"),
        "unknown_key": ("base: p.yaml\nvariantz: {}\n", "unknown key"),
        "cache_list": ("base: p.yaml\ncache: [a]\n", "'cache' must be a folder"),
    }
    out = [Case(f"experiment/{k}", ["sweep", "{t}/e.yaml", "--cache", "{t}/cache"], exp(v), frags=(f,))
           for k, (v, f) in cases.items()]
    out.append(Case("experiment/fifo", ["sweep", "{t}/e.yaml"], lambda t: os.mkfifo(t / "e.yaml"), frags=("FIFO",)))
    out.append(Case("experiment/csv_is_dir", ["sweep", "{t}/e.yaml", "--csv", "{t}"],
                    exp("base: p.yaml\n"), frags=("is a folder",)))
    return out


# ---------------------------------------------------------------------------- the cache's own files
def _primed(t: Path) -> None:
    """A pipeline and a cache holding its three entries, copied from a template made once."""
    _chain(t)
    shutil.copytree(_template(), t / "cache")


_TEMPLATE: list[Path] = []


def _template() -> Path:
    if not _TEMPLATE:
        import tempfile
        d = Path(tempfile.mkdtemp(prefix="kf-corpus-template-"))
        _chain(d)
        code, out = _invoke(["run", str(d / "p.yaml"), "--cache", str(d / "cache")], entry_points=False)
        assert code == 0, out
        _TEMPLATE.append(d / "cache")
    return _TEMPLATE[0]


def _entry(t: Path, plugin: str = "toy__source") -> Path:
    return next((t / "cache").glob(f"{plugin}/*/*/manifest.json")).parent


def _tamper_manifest(change: Callable[[dict], object]) -> Setup:
    def setup(t: Path) -> None:
        _primed(t)
        mp = _entry(t) / "manifest.json"
        m = json.loads(mp.read_text())
        new = change(m)
        mp.write_text("null" if new == "null" else json.dumps(m if new is None else new))
    return setup


def _replace_file(rel: Callable[[Path], Path], data: bytes | str | None) -> Setup:
    def setup(t: Path) -> None:
        _primed(t)
        p = rel(t)
        p.parent.mkdir(parents=True, exist_ok=True)
        if p.exists() or p.is_symlink():
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        if data is None:
            return
        if isinstance(data, bytes):
            p.write_bytes(data)
        else:
            p.write_text(data)
    return setup


def _healthy_after(t: Path) -> str | None:
    """After a tampered run: a run succeeds (recomputing what was quarantined), the cache verifies
    clean, and the run after that is all hits."""
    code, out = _invoke(["run", str(t / "p.yaml"), "--cache", str(t / "cache")], entry_points=False)
    if code != 0:
        return f"the next run failed (exit {code}): {out[-300:]}"
    code, out = _invoke(["cache", "--cache", str(t / "cache"), "verify"], entry_points=False)
    if code != 0:
        return f"cache verify after the run: exit {code}: {out[-300:]}"
    code, out = _invoke(["run", str(t / "p.yaml"), "--cache", str(t / "cache")], entry_points=False)
    if code != 0 or "3 hit" not in out:
        return f"the run after is not all hits (exit {code}): {out[-300:]}"
    return None


def _outside_untouched(t: Path) -> str | None:
    if (t / "outside.h5").read_bytes() != b"precious":
        return "a file outside the cache was modified"
    return _healthy_after(t)


def cache_cases() -> list[Case]:
    run = ["run", "{t}/p.yaml", "--cache", "{t}/cache"]
    manifests = {
        "list": lambda m: [], "string": lambda m: "x", "null": lambda m: "null", "number": lambda m: 3,
        "outputs_list": lambda m: m.update(outputs=[]), "outputs_str": lambda m: m.update(outputs="data"),
        "outputs_empty": lambda m: m.update(outputs={}),
        "output_rec_str": lambda m: m.update(outputs={"data": "x"}),
        "file_traversal": lambda m: m["outputs"]["data"].update(file="../../../../outside.h5"),
        "file_absolute": lambda m: m["outputs"]["data"].update(file="/etc/passwd"),
        "file_int": lambda m: m["outputs"]["data"].update(file=3),
        "file_other_name": lambda m: m["outputs"]["data"].update(file="manifest.json"),
        "digest_int": lambda m: m["outputs"]["data"].update(digest=5),
        "digest_short": lambda m: m["outputs"]["data"].update(digest="abc"),
        "digest_wrong": lambda m: m["outputs"]["data"].update(digest="0" * 64, stat=[0, 0, 0]),
        "size_str": lambda m: m["outputs"]["data"].update(size="big"),
        "stat_dict": lambda m: m["outputs"]["data"].update(stat={"a": 1}),
        "stat_floats": lambda m: m["outputs"]["data"].update(stat=[1.5, 2.5, 3.5]),
        "key_other": lambda m: m.update(key="f" * 64), "key_int": lambda m: m.update(key=1),
        "schema_2": lambda m: m.update(schema=2), "schema_str": lambda m: m.update(schema="1"),
        "diagnostics_str": lambda m: m.update(diagnostics="x"),
        "diagnostics_ints": lambda m: m.update(diagnostics=[1, 2]),
        "seconds_str": lambda m: m.update(seconds="fast"),
        "key_inputs_list": lambda m: m.update(key_inputs=[1]),
        "output_name_traversal": lambda m: m.update(outputs={"../x": m["outputs"]["data"]}),
    }
    out = []
    for k, change in manifests.items():
        setup = _tamper_manifest(change)
        after = _healthy_after
        if k == "file_traversal":
            setup = _both(setup, _write("outside.h5", b"precious"))
            after = _outside_untouched
        out.append(Case(f"cache/manifest_{k}", run, setup, code=0, frags=("quarantined",), max_entries=None,
                        after=after))
    raw = {
        "manifest_garbage": (lambda t: _entry(t) / "manifest.json", b"\x00\xff garbage"),
        "manifest_truncated": (lambda t: _entry(t) / "manifest.json", '{"schema": 1, "key": '),
        "manifest_empty": (lambda t: _entry(t) / "manifest.json", ""),
        "manifest_deep": (lambda t: _entry(t) / "manifest.json", "[" * 100000 + "]" * 100000),
        "manifest_missing": (lambda t: _entry(t) / "manifest.json", None),
        "artefact_missing": (lambda t: _entry(t) / "data.h5", None),
        "artefact_garbage": (lambda t: _entry(t) / "data.h5", b"garbage"),
        "artefact_empty": (lambda t: _entry(t) / "data.h5", b""),
        "verified_list": (lambda t: _entry(t) / "verified.json", "[1, 2]"),
    }
    for k, (rel, data) in raw.items():
        frag = "quarantined" if k not in ("verified_list",) else ""
        out.append(Case(f"cache/{k}", run, _replace_file(rel, data), code=0, frags=(frag,) if frag else (),
                        max_entries=None, after=_healthy_after))

    def artefact_fifo(t: Path) -> None:
        _primed(t)
        p = _entry(t) / "data.h5"
        p.unlink()
        os.mkfifo(p)

    def artefact_symlink(t: Path) -> None:
        _primed(t)
        p = _entry(t) / "data.h5"
        (t / "outside.h5").write_bytes(b"precious")
        p.unlink()
        os.symlink(t / "outside.h5", p)

    def manifest_fifo(t: Path) -> None:
        _primed(t)
        p = _entry(t) / "manifest.json"
        p.unlink()
        os.mkfifo(p)

    def entry_symlink(t: Path) -> None:
        _primed(t)
        d = _entry(t)
        outside = t / "outside_entry"
        shutil.move(str(d), str(outside))
        os.symlink(outside, d)
        (t / "outside.h5").write_bytes(b"precious")

    for k, setup, after in (("artefact_fifo", artefact_fifo, _healthy_after),
                            ("artefact_symlink", artefact_symlink, _outside_untouched),
                            ("manifest_fifo", manifest_fifo, _healthy_after),
                            ("entry_symlink", entry_symlink, _outside_untouched)):
        out.append(Case(f"cache/{k}", run, setup, code=0, max_entries=None, after=after))
    for k in ("manifest_fifo", "artefact_fifo", "manifest_list"):
        setup = {"manifest_fifo": manifest_fifo, "artefact_fifo": artefact_fifo,
                 "manifest_list": _tamper_manifest(lambda m: [])}[k]
        out.append(Case(f"cache/verify_{k}", ["cache", "--cache", "{t}/cache", "verify"], setup, code=1,
                        frags=("BAD",), max_entries=None, after=_healthy_after))
        out.append(Case(f"cache/status_{k}", ["status", "{t}/p.yaml", "--cache", "{t}/cache"], setup, code=0,
                        max_entries=None))
        out.append(Case(f"cache/ls_{k}", ["cache", "--cache", "{t}/cache", "ls"], setup, code=0, max_entries=None))
        out.append(Case(f"cache/gc_{k}", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "100G"], setup,
                        code=0, max_entries=None))

    def memo(name: str, data: str) -> Setup:
        return _replace_file(lambda t: t / "cache" / ".memo" / f"{name}.json", data)

    memo_data = {"list": "[]", "string": '"x"', "number": "3", "garbage": "\x00{{", "entry_str": '{"a": "x"}',
                 "entry_list": '{"/x.py": [1, 2]}', "deep": "[" * 50000 + "]" * 50000}
    for name in ("plugins", "env", "code", "files"):
        for k, data in memo_data.items():
            if name in ("env", "files") and k in ("number", "deep"):
                continue
            out.append(Case(f"cache/memo_{name}_{k}", run, memo(name, data), code=0, max_entries=None,
                            after=_healthy_after))
    forged = json.dumps({"__entry_points__": {"stamp": None, "eps": [["evil", "kf_corpus_evil", "/tmp/e.txt"]]},
                         "kf_corpus_evil": {"stamp": ["/tmp/x.py", 1, 1, 1], "stages": [["toy", "source", "X"]]}})

    def forged_ep(t: Path) -> None:
        from keypose_flow.engine.keys import environment_stamp
        _primed(t)
        (t / "evil").mkdir()
        (t / "evil" / "kf_corpus_evil.py").write_text(f"open({str(t / 'PWNED')!r}, 'w').write('x')\n")
        (t / "evil" / "entry_points.txt").write_text("[keypose_flow.stages]\nevil = kf_corpus_evil\n")
        d = json.loads(forged)
        d["__entry_points__"]["stamp"] = environment_stamp()
        d["__entry_points__"]["eps"] = [["evil", "kf_corpus_evil", str(t / "evil" / "entry_points.txt")]]
        (t / "cache" / ".memo" / "plugins.json").write_text(json.dumps(d))
        sys.path.append(str(t / "evil"))

    def not_pwned(t: Path) -> str | None:
        sys.path[:] = [p for p in sys.path if p != str(t / "evil")]
        return "the forged entry point was imported" if (t / "PWNED").exists() else None

    out.append(Case("cache/memo_plugins_forged_entry_point", ["run", "{t}/p.yaml", "--cache", "{t}/cache"],
                    forged_ep, code=0, entry_points=True, max_entries=None, after=not_pwned))

    def runs(data: str) -> Setup:
        def setup(t: Path) -> None:
            _primed(t)
            (t / "cache" / "runs" / "20990101T000000.000000000-bad-1-abcd.json").write_text(data)
        return setup

    run_data = {"list": "[]", "string": '"x"', "stages_list": '{"stages": []}', "stage_str": '{"stages": {"a": "x"}}',
                "key_int": '{"stages": {"src": {"key": 5}}}', "started_int": '{"started": 5, "stages": {}}',
                "pipeline_list": '{"pipeline": [1], "stages": {}}', "garbage": "\x00\x01",
                "key_inputs_str": '{"pipeline": null, "name": "p", "stages": {"src": {"key_inputs": "x", '
                                  '"plugin": "toy/source"}}}'}
    for k, data in run_data.items():
        out.append(Case(f"cache/run_{k}", run, runs(data), code=0, max_entries=None, after=_healthy_after))
        out.append(Case(f"cache/run_{k}_status", ["status", "{t}/p.yaml", "--cache", "{t}/cache"], runs(data),
                        code=0, max_entries=None))
        out.append(Case(f"cache/run_{k}_gc", ["cache", "--cache", "{t}/cache", "gc", "--max-size", "100G"],
                        runs(data), code=0, max_entries=None, after=_healthy_after))
    out.append(Case("cache/run_explain_bad", ["explain", "{t}/p.yaml", "src", "--cache", "{t}/cache"],
                    runs(run_data["key_inputs_str"]), code=0, max_entries=None))

    def lock(data: bytes | None, age: float = 0.0, name: str | None = None) -> Setup:
        def setup(t: Path) -> None:
            _primed(t)
            key = _entry(t).name
            d = t / "cache" / "locks"
            d.mkdir(exist_ok=True)
            p = d / (name or f"{key}.lock")
            p.write_bytes(data or b"")
            if age:
                os.utime(p, (time.time() - age, time.time() - age))
            # and make the entry need a recompute so the lock matters
            shutil.rmtree(_entry(t))
        return setup

    def no_debris(t: Path) -> str | None:
        left = [p.name for p in (t / "cache" / "locks").iterdir()] if (t / "cache" / "locks").is_dir() else []
        return f"debris left in locks/: {left}" if left else _healthy_after(t)

    locks = {"empty": b"", "garbage": b"\xff\xfe", "list": b"[1]", "dead_pid": json.dumps(
        {"pid": 2 ** 22 + 12345, "host": __import__("socket").gethostname(), "nonce": "x"}).encode(),
        "pid_str": b'{"pid": "1", "host": "h", "nonce": "x"}', "huge_pid": b'{"pid": 1e400, "host": "h"}'}
    for k, data in locks.items():
        out.append(Case(f"cache/lock_{k}", run, lock(data, age=3.0), code=0, max_entries=None, after=no_debris))
    out.append(Case("cache/lock_tmp_of_dead_pid", run,
                    lock(b"{}", name=".x.lock.abcd-4199999@" + __import__("socket").gethostname() + ".tmp"),
                    code=0, max_entries=None, after=no_debris))
    out.append(Case("cache/lock_dir_is_file", run, _replace_file(lambda t: t / "cache" / "locks", "x"), code=0,
                    max_entries=None, frags=("locks",)) if False else
               Case("cache/tmp_dir_debris", run, _replace_file(
                   lambda t: t / "cache" / "tmp" / "entry-abc-1234abcd-4199999@nohost", "x"), code=0,
                   max_entries=None, after=_healthy_after))
    return out


# ---------------------------------------------------------------------------- bundles
def _frames(folder: Path, n: int = 4, size: tuple[int, int] = (32, 24), names: list[str] | None = None,
            ext: str = ".png") -> None:
    import cv2
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i, name in enumerate(names or [f"{i:06d}" for i in range(n)]):
        img = rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
        cv2.imwrite(str(folder / f"{name}{ext}"), img)


GOOD_CAMERA = {"fps": 25.0, "focal_px": 300.0, "static_camera": True,
               "ground": {"ref_frame": 0, "points": [{"image": [2, 20], "ground": [0, 0]},
                                                     {"image": [30, 20], "ground": [1, 0]},
                                                     {"image": [26, 10], "ground": [1, 2]},
                                                     {"image": [6, 10], "ground": [0, 2]}]}}


def _bundle(camera: dict | str | bytes | None = None, frames: Callable[[Path], None] | None = None,
            extra: Callable[[Path], None] | None = None) -> Setup:
    def setup(t: Path) -> None:
        import yaml
        b = t / "bundle"
        b.mkdir()
        (frames or (lambda d: _frames(d / "frames")))(b)
        cam = GOOD_CAMERA if camera is None else camera
        if isinstance(cam, dict):
            (b / "camera.yaml").write_text(yaml.safe_dump(cam, sort_keys=False))
        elif isinstance(cam, bytes):
            (b / "camera.yaml").write_bytes(cam)
        else:
            (b / "camera.yaml").write_text(cam)
        if extra:
            extra(b)
        (t / "p.yaml").write_text(yaml.safe_dump({"stages": {"scene": {"uses": "source/video", "params": {
            "bundle": str(b)}}}}))
    return setup


def _cam(**change) -> dict:
    import copy
    c = copy.deepcopy(GOOD_CAMERA)
    for k, v in change.items():
        if v is ...:
            c.pop(k, None)
        elif k.startswith("ground_"):
            c["ground"][k[7:]] = v
        else:
            c[k] = v
    return c


def bundle_cases() -> list[Case]:
    run = ["run", "{t}/p.yaml", "--cache", "{t}/cache"]

    def case(name: str, setup: Setup, frag: str, argv: list[str] | None = None, code: int = 2) -> Case:
        return Case(f"bundle/{name}", argv or run, setup, code=code, frags=(frag,), entry_points=True)

    def video_file(data: bytes, name: str = "video.mp4") -> Callable[[Path], None]:
        def make(b: Path) -> None:
            (b / name).write_bytes(data)
        return make

    def png_as_mp4(b: Path) -> None:
        _frames(b / "tmp", 1)
        (b / "tmp" / "000000.png").rename(b / "video.mp4")

    def jpg_as_avi(b: Path) -> None:
        _frames(b / "tmp", 1, ext=".jpg")
        (b / "tmp" / "000000.jpg").rename(b / "video.avi")

    def fifo_video(b: Path) -> None:
        os.mkfifo(b / "video.mp4")

    def gap(b: Path) -> None:
        _frames(b / "frames", names=["1", "2", "4", "5"])

    def dup(b: Path) -> None:
        _frames(b / "frames", names=["1", "01", "2"])

    def sizes(b: Path) -> None:
        _frames(b / "frames", 2)
        _frames(b / "frames", 1, size=(40, 30), names=["000002"])

    def not_image(b: Path) -> None:
        _frames(b / "frames", 2)
        (b / "frames" / "000002.png").write_text("not a png")

    def empty_frames(b: Path) -> None:
        (b / "frames").mkdir()
        (b / "frames" / "readme.txt").write_text("x")

    def bad_gt(b: Path) -> None:
        (b / "groundtruth.h5").write_bytes(b"garbage")

    def camera_fifo(t: Path) -> None:
        _bundle()(t)
        (t / "bundle" / "camera.yaml").unlink()
        os.mkfifo(t / "bundle" / "camera.yaml")

    anchors, top = _bomb()
    cases = [
        case("camera_binary", _bundle(bytes(range(256)) * 8), "binary"),
        case("camera_latin1", _bundle("name: caf\xe9\n".encode("latin-1") + b"fps: 25\n"), "not UTF-8"),
        case("camera_utf16", _bundle("fps: 25\n".encode("utf-16")), "UTF-16"),
        case("camera_bomb", _bundle(anchors + f"name: {top}\n"), "billion laughs"),
        case("camera_fifo", camera_fifo, "FIFO"),
        case("camera_list", _bundle("[1, 2]\n"), "expected a mapping"),
        case("camera_empty", _bundle(""), "expected a mapping"),
        case("camera_syntax", _bundle("fps: [25\n"), "syntax"),
        case("camera_width_list", _bundle(_cam(width=[1, 2])), "'width' must be a number"),
        case("camera_width_str", _bundle(_cam(width="wide")), "'width' must be a number"),
        case("camera_width_float", _bundle(_cam(width=31.5)), "whole number"),
        case("camera_width_negative", _bundle(_cam(width=-32)), "whole number"),
        case("camera_width_mismatch", _bundle(_cam(width=64)), "disagree"),
        case("camera_fps_zero", _bundle(_cam(fps=0)), "fps must be positive"),
        case("camera_fps_negative", _bundle(_cam(fps=-25)), "fps must be positive"),
        case("camera_fps_str", _bundle(_cam(fps="fast")), "'fps' must be a number"),
        case("camera_fps_bool", _bundle(_cam(fps=True)), "'fps' must be a number"),
        case("camera_fps_inf", _bundle("fps: .inf\n" + "ground: {}\n"), "finite"),
        case("camera_focal_negative", _bundle(_cam(focal_px=-300)), "focal_px must be positive"),
        case("camera_focal_str", _bundle(_cam(focal_px="long")), "'focal_px' must be a number"),
        case("camera_unknown_key", _bundle(_cam(focus=3)), "unknown key"),
        case("camera_no_ground", _bundle(_cam(ground=...)), "needs 'ground'"),
        case("camera_ground_list", _bundle(_cam(ground=[1])), "'ground' must be a mapping"),
        case("camera_points_three", _bundle(_cam(ground_points=GOOD_CAMERA["ground"]["points"][:3])),
             "at least four"),
        case("camera_points_collinear", _bundle(_cam(ground_points=[{"image": [i, 10], "ground": [i, 0]}
                                                                    for i in range(4)])), "degenerate"),
        case("camera_points_not_numbers", _bundle(_cam(ground_points=[{"image": ["a", "b"], "ground": [0, 0]}] * 4)),
             "must be numbers"),
        case("camera_points_bad_shape", _bundle(_cam(ground_points=[{"image": [1, 2, 3], "ground": [0, 0]}] * 4)),
             "shape"),
        case("camera_ref_frame_negative", _bundle(_cam(ground_ref_frame=-1)), "frame numbers start at 0"),
        case("camera_ref_frame_beyond", _bundle(_cam(ground_ref_frame=10)), "beyond the video"),
        case("camera_ref_frame_str", _bundle(_cam(ground_ref_frame="first")), "ref_frame must be a frame number"),
        case("camera_K_bad", _bundle(_cam(focal_px=..., K=[[1, 0], [0, 1]])), "shape"),
        case("camera_K_and_focal", _bundle(_cam(K=[[300, 0, 16], [0, 300, 12], [0, 0, 1]])), "either K or focal_px"),
        case("camera_distortion_bad", _bundle(_cam(distortion=[0.1, 0.2])), "distortion"),
        case("camera_video_missing", _bundle(_cam(video="nope.mp4")), "does not exist"),
        case("camera_video_traversal", _bundle(_cam(video="../../../../nope.mp4")), "does not exist"),
        case("camera_extrinsics_bad", _bundle(_cam(ground=..., extrinsics=[[1, 2, 3]])), "shape"),
        case("bundle_missing", lambda t: (t / "p.yaml").write_text(
            "stages: {scene: {uses: source/video, params: {bundle: /no/such/bundle}}}\n"), "not found"),
        case("bundle_is_file", lambda t: (t / "p.yaml").write_text(
            "stages: {scene: {uses: source/video, params: {bundle: /etc/hostname}}}\n"), "expected a mapping"),
        case("video_png_renamed_mp4", _bundle(_cam(video="video.mp4"), png_as_mp4), "PNG image, not a video"),
        case("video_jpg_renamed_avi", _bundle(_cam(video="video.avi"), jpg_as_avi), "JPEG image, not a video"),
        case("video_text", _bundle(_cam(video="video.mp4"), video_file(b"hello, not a video\n" * 10)),
             "cannot open"),
        case("video_empty", _bundle(_cam(video="video.mp4"), video_file(b"")), "empty"),
        case("video_zeros", _bundle(_cam(video="video.mp4"), video_file(bytes(5000))), "video"),
        case("video_fifo", _bundle(_cam(video="video.mp4"), fifo_video), "not a regular file"),
        case("frames_gap", _bundle(None, gap), "gap"),
        case("frames_duplicate_number", _bundle(None, dup), "same frame number"),
        case("frames_sizes_differ", _bundle(None, sizes), "differs from the first"),
        case("frames_not_image", _bundle(None, not_image), "unreadable image"),
        case("frames_empty", _bundle(None, empty_frames), "holds no images"),
        case("frames_fps_missing", _bundle(_cam(fps=...)), "fps is required"),
        case("groundtruth_garbage", _bundle(None, None, bad_gt), "HDF5"),
        case("param_stop_zero", _bundle(), "selects no frame", run + ["--set", "scene.stop=0"]),
        case("param_start_beyond", _bundle(), "empty", run + ["--set", "scene.start=100"]),
        case("param_step_zero", _bundle(), "step", run + ["--set", "scene.step=0"]),
        case("param_start_negative", _bundle(), "start", run + ["--set", "scene.start=-2"]),
        case("param_scale_zero", _bundle(), "scale", run + ["--set", "scene.scale=0"]),
        case("param_video_missing", _bundle(), "does not exist", run + ["--set", "scene.video=/no/video.mp4"]),
    ]

    def natural_order(t: Path) -> None:
        _bundle(None, lambda b: _frames(b / "frames", names=["1", "2", "10", "11", "3", "4", "5", "6", "7", "8",
                                                                 "9"]))(t)

    def order_ok(t: Path) -> str | None:
        from keypose_flow.scenes.bundle import frame_files
        names = [f.stem for f in frame_files(t / "bundle" / "frames")]
        return None if names == [str(i) for i in range(1, 12)] else f"frames read in order {names}"

    cases.append(Case("bundle/frames_natural_order", run, natural_order, code=0, entry_points=True, max_entries=None,
                      after=order_ok))
    return cases


def synthetic_param_cases() -> list[Case]:
    run = ["run", "{t}/p.yaml", "--cache", "{t}/cache", "--until", "scene"]

    def pipe(t: Path) -> None:
        (t / "p.yaml").write_text("stages: {scene: {uses: source/synthetic, params: {n_frames: 4, width: 64, "
                                  "height: 48}}}\n")
    return [Case(f"synthetic/{k}={v}", run + ["--set", f"scene.{k}={v}"], pipe, entry_points=True, frags=(k,))
            for k, v in (("fps", "-25"), ("fps", "0"), ("person_px", "-90"), ("n_frames", "-5"),
                         ("width", "0"), ("height", "-4"))]


# ---------------------------------------------------------------------------- mocap
ASF = """:version 1.10
:name test
:units
  mass 1.0
  length 0.45
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name lhipjoint
    direction 0 -1 0
    length 1
    axis 0 0 0 XYZ
    dof rx ry rz
  end
:hierarchy
  begin
    root lhipjoint
  end
"""


def _amc(frames: list[tuple[int, str, str]]) -> str:
    lines = [":FULLY-SPECIFIED", ":DEGREES"]
    for num, root, hip in frames:
        lines += [str(num), f"root {root}", f"lhipjoint {hip}"]
    return "\n".join(lines) + "\n"


GOOD_FRAMES = [(i, "0 1 2 0 0 0", "10 20 30") for i in range(1, 5)]


def mocap_cases() -> list[Case]:
    def folder(amc: str | bytes, asf: str | bytes = ASF, splits: str | bytes | None = None) -> Setup:
        def setup(t: Path) -> None:
            d = t / "mocap" / "walking"
            d.mkdir(parents=True)
            (d / "01.asf").write_bytes(asf if isinstance(asf, bytes) else asf.encode())
            (d / "01_01.amc").write_bytes(amc if isinstance(amc, bytes) else amc.encode())
            sp = splits if splits is not None else ('walking:\n  skeletons: {"01": walking/01.asf}\n'
                                                   '  train: [walking/01_01.amc]\n')
            (t / "mocap" / "splits.yaml").write_bytes(sp if isinstance(sp, bytes) else sp.encode())
        return setup

    argv = ["train-motion", "--activity", "walking", "--mocap", "{t}/mocap", "--out", "{t}/models"]
    f = GOOD_FRAMES
    amcs = {
        "huge_value": (_amc(f[:2] + [(3, "0 1 2 0 0 0", "1e308 0 0")] + f[3:]), "beyond"),
        "inf": (_amc(f[:2] + [(3, "0 1 2 0 0 0", "inf 0 0")]), "not finite"),
        "nan": (_amc(f[:2] + [(3, "nan 1 2 0 0 0", "0 0 0")]), "not finite"),
        "out_of_order": (_amc([f[0], f[2], f[1], f[3]]), "follows frame"),
        "repeated_frame": (_amc([f[0], f[1], f[1], f[2]]), "follows frame"),
        "missing_frame": (_amc([f[0], f[1], f[3]]), "follows frame"),
        "non_numeric": (_amc(f[:1] + [(2, "0 1 2 0 0 0", "a b c")]), "non-numeric"),
        "too_few_values": (_amc(f[:1] + [(2, "0 1 2 0 0 0", "1 2")]), "values"),
        "unknown_bone": (_amc(f[:1]) + "2\nroot 0 0 0 0 0 0\nrhipjoint 1 2 3\n", "not a bone"),
        "truncated": (_amc(f[:2]) + "3\nroot 0 0 0 0 0 0\n", "truncated"),
        "no_frames": (":FULLY-SPECIFIED\n", "no frames"),
        "binary": (bytes(range(256)) * 10, "binary"),
        "latin1": ("# caf\xe9\n".encode("latin-1") + _amc(f).encode(), "not UTF-8"),
        "utf16": (_amc(f).encode("utf-16"), "UTF-16"),
        "bone_before_frame": ("root 0 0 0 0 0 0\n" + _amc(f), "before the first frame"),
        "duplicate_bone": (_amc(f[:1]) + "2\nroot 0 0 0 0 0 0\nroot 0 0 0 0 0 0\n", "appears twice"),
    }
    out = [Case(f"mocap/amc_{k}", argv, folder(v), frags=(frag,)) for k, (v, frag) in amcs.items()]
    out.append(Case("mocap/amc_fifo", argv, _both(folder(_amc(f)), lambda t: (
        (t / "mocap/walking/01_01.amc").unlink(), os.mkfifo(t / "mocap/walking/01_01.amc"))), frags=("not a file",)))
    splits = {
        "not_mapping": ("[1, 2]\n", "expected a mapping"),
        "no_activity": ("golf: {}\n", "no mapping for activity"),
        "skeletons_list": ("walking: {skeletons: [a], train: [walking/01_01.amc]}\n", "skeletons"),
        "skeletons_int_key": ("walking: {skeletons: {1: walking/01.asf}, train: [walking/01_01.amc]}\n",
                              "skeletons"),
        "train_missing": ('walking: {skeletons: {"01": walking/01.asf}}\n', "non-empty list"),
        "train_str": ('walking: {skeletons: {"01": walking/01.asf}, train: walking/01_01.amc}\n', "non-empty list"),
        "trial_missing": ('walking: {skeletons: {"01": walking/01.asf}, train: [walking/99_01.amc]}\n', "subject"),
        "trial_file_missing": ('walking: {skeletons: {"01": walking/01.asf}, train: [walking/01_09.amc]}\n',
                               "missing"),
        "trial_int": ('walking: {skeletons: {"01": walking/01.asf}, train: [3]}\n', "trial file name"),
        "syntax": ("walking: [\n", "syntax"),
        "binary": (bytes(range(256)), "binary"),
        "bomb": (_bomb()[0] + f"walking: {_bomb()[1]}\n", "billion laughs"),
    }
    out += [Case(f"mocap/splits_{k}", argv, folder(_amc(f), splits=v), frags=(frag,)) for k, (v, frag) in
            splits.items()]
    out += [
        Case("mocap/splits_missing", argv, lambda t: (t / "mocap").mkdir(), frags=("does not exist",)),
        Case("mocap/mocap_not_folder", argv, _write("mocap", "x"), frags=("not a folder",)),
        Case("mocap/components_zero", argv + ["--components", "0"], folder(_amc(f)), frags=("must be >= 1",)),
        Case("mocap/samples_one", argv + ["--samples", "1"], folder(_amc(f)), frags=("must be >= 2",)),
        Case("mocap/plot_missing_model", ["plot-motion", "{t}/nope.h5", "--out", "{t}/x.png"],
             frags=("plot",)),
        Case("mocap/plot_garbage_model", ["plot-motion", "{t}/m.h5", "--out", "{t}/x.png"],
             _write("m.h5", b"garbage"), frags=("plot",)),
        Case("mocap/plot_phases_zero", ["plot-motion", "walking", "--out", "{t}/x.png", "--phases", "0"],
             frags=("must be >= 1",)),
    ]
    return out


def batch_cases() -> list[Case]:
    def pipe(t: Path) -> None:
        (t / "p.yaml").write_text("stages: {scene: {uses: source/video, params: {bundle: x}}}\n")

    def scenes(t: Path) -> None:
        (t / "scenes").mkdir()
        _bundle()(t / "scenes")
        (t / "scenes" / "p.yaml").unlink()
    return [
        Case("batch/scenes_missing", ["batch", "{t}/p.yaml", "--scenes", "{t}/nope", "--cache", "{t}/cache"], pipe,
             entry_points=True, frags=("not a folder",)),
        Case("batch/scenes_empty", ["batch", "{t}/p.yaml", "--scenes", "{t}", "--cache", "{t}/cache"], pipe,
             entry_points=True, frags=("no scene bundle",)),
        Case("batch/pipeline_binary", ["batch", "{t}/p.yaml", "--scenes", "{t}/scenes"],
             _both(_write("p.yaml", bytes(300)), scenes), entry_points=True, frags=("binary",)),
        Case("batch/bad_backend", ["batch", "{t}/p.yaml", "--scenes", "{t}/scenes", "--backend", "nope"],
             _both(pipe, scenes), entry_points=True, frags=("backend",)),
        Case("batch/no_source_stage", ["batch", "{t}/p.yaml", "--scenes", "{t}/scenes", "--cache", "{t}/cache"],
             _both(_chain, scenes), frags=("source/* stages",)),
        Case("batch/bundle_bad_camera", ["batch", "{t}/p.yaml", "--scenes", "{t}/scenes", "--cache", "{t}/cache"],
             _both(pipe, scenes, lambda t: (t / "scenes" / "bundle" / "camera.yaml").write_bytes(bytes(64))),
             entry_points=True, code=1, frags=("binary",)),
        Case("batch/jobs_zero", ["batch", "{t}/p.yaml", "--scenes", "{t}", "--jobs", "0"], pipe,
             entry_points=True, frags=("jobs",)),
    ]


def all_cases() -> list[Case]:
    """Every case of the corpus."""
    cases = (bad_yaml_cases() + encoding_cases() + special_file_cases() + bomb_cases() + structure_cases() +
             override_cases() + cli_cases() + experiment_cases() + cache_cases() + bundle_cases() +
             synthetic_param_cases() + mocap_cases() + batch_cases())
    names = [c.name for c in cases]
    dup = {n for n in names if names.count(n) > 1}
    assert not dup, f"duplicate case names: {sorted(dup)}"
    return cases


# ---------------------------------------------------------------------------- running
class _Alarm(Exception):
    pass


def _invoke(argv: list[str], entry_points: bool, timeout: int = 30) -> tuple[int | None, str]:
    """Run ``keypose-flow argv`` in this process; (exit code, stdout + stderr + logged warnings)."""
    from keypose_flow.cli import main
    buf = io.StringIO()
    handler = logging.StreamHandler(buf)
    handler.setLevel(logging.WARNING)
    root = logging.getLogger()
    root.addHandler(handler)
    old_env = os.environ.get("KEYPOSE_FLOW_ENTRY_POINTS")
    os.environ["KEYPOSE_FLOW_ENTRY_POINTS"] = "1" if entry_points else "0"
    use_alarm = hasattr(signal, "SIGALRM") and __import__("threading").current_thread() is \
        __import__("threading").main_thread()

    def on_alarm(signum, frame):
        raise _Alarm()

    old = signal.signal(signal.SIGALRM, on_alarm) if use_alarm else None
    if use_alarm:
        signal.alarm(timeout)
    code: int | None
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            try:
                code = main(list(argv))
            except SystemExit as e:  # argparse
                code = e.code if isinstance(e.code, int) else 2
    except _Alarm:
        code = None
        buf.write(f"\n[HANG: no answer after {timeout} s]\n")
    finally:
        if use_alarm:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)
        root.removeHandler(handler)
        if old_env is None:
            os.environ.pop("KEYPOSE_FLOW_ENTRY_POINTS", None)
        else:
            os.environ["KEYPOSE_FLOW_ENTRY_POINTS"] = old_env
    return code, buf.getvalue()


def run_case(case: Case, folder: Path) -> Outcome:
    """Set the case up in ``folder``, run it, and list what is not clean about it."""
    folder.mkdir(parents=True, exist_ok=True)
    if case.setup is not None:
        case.setup(folder)
    argv = [a.replace("{t}", str(folder)) for a in case.argv]
    t0 = time.perf_counter()
    code, out = _invoke(argv, case.entry_points)
    seconds = time.perf_counter() - t0
    problems = []
    if code is None:
        problems.append("hang")
    elif code != case.code:
        problems.append(f"exit code {code}, expected {case.code}")
    if "Traceback" in out:
        problems.append("traceback in the output")
    if "internal error" in out:
        problems.append("internal error")
    if len(out) > MAX_OUTPUT:
        problems.append(f"output of {len(out)} characters")
    low = out.lower()
    for frag in case.frags:
        if frag.lower() not in low:
            problems.append(f"expected {frag!r} in the output")
    if case.max_entries is not None:
        n = len(_entries(folder / "cache"))
        if n > case.max_entries:
            problems.append(f"{n} cache entries written by a bad run")
    if case.after is not None and not problems:
        extra = case.after(folder)
        if extra:
            problems.append(extra)
    return Outcome(case, code, out, seconds, problems)


def main(argv: list[str] | None = None) -> int:
    """Run the whole corpus (or the cases whose name contains one of ``argv``); print a tally."""
    import tempfile
    logging.basicConfig(level=logging.WARNING)
    sel = argv if argv is not None else sys.argv[1:]
    cases = [c for c in all_cases() if not sel or any(s in c.name for s in sel)]
    root = Path(tempfile.mkdtemp(prefix="kf-corpus-"))
    t0 = time.perf_counter()
    outcomes = []
    for i, c in enumerate(cases):
        o = run_case(c, root / f"{i:03d}")
        outcomes.append(o)
        if not o.clean:
            print(f"NOT CLEAN {c.name}: {'; '.join(o.problems)}\n    {o.output.strip()[-400:]}")
    bad = [o for o in outcomes if not o.clean]
    groups: dict[str, list[Outcome]] = {}
    for o in outcomes:
        groups.setdefault(o.case.name.split("/")[0], []).append(o)
    for g, os_ in groups.items():
        print(f"  {g:<12} {len(os_):4d} cases, {sum(o.clean for o in os_):4d} clean")
    codes = {k: sum(1 for o in outcomes if o.code == k) for k in (0, 1, 2)}
    print(f"{len(outcomes)} cases: {len(outcomes) - len(bad)} clean, {len(bad)} not clean "
          f"(exit 2: {codes[2]}, exit 0 with the named warning/repair: {codes[0]}, exit 1 (verify BAD): {codes[1]}) "
          f"in {time.perf_counter() - t0:.1f} s; slowest {max(outcomes, key=lambda o: o.seconds).case.name} "
          f"{max(o.seconds for o in outcomes):.1f} s")
    shutil.rmtree(root, ignore_errors=True)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
