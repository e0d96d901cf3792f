"""Pipeline validation: a corpus of bad YAML files, each with the message (and line) it must produce."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from keypose_flow.engine.errors import PipelineError
from keypose_flow.engine.registry import Registry
from keypose_flow.engine.spec import load_spec, parse_set, resolve

BAD = Path(__file__).resolve().parent / "bad_yaml"
CASES = sorted(BAD.glob("*.yaml"))


def expectations(path: Path) -> tuple[list[str], int | None]:
    text = path.read_text()
    frags = re.findall(r"^# expect: (.*)$", text, flags=re.M)
    line = re.search(r"^# line: (\d+)$", text, flags=re.M)
    return frags, int(line.group(1)) if line else None


def validate(path: Path):
    return resolve(load_spec(path), Registry(entry_points=False))


def test_corpus_is_not_empty():
    assert len(CASES) >= 25
    for p in CASES:
        assert expectations(p)[0], f"{p.name} has no '# expect:' line"


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_bad_yaml_is_rejected_with_its_message_and_line(path):
    frags, line = expectations(path)
    with pytest.raises(PipelineError) as ei:
        validate(path)
    msg = str(ei.value)
    for frag in frags:
        assert frag in msg, f"{path.name}: expected {frag!r} in:\n{msg}"
    if line is not None:
        assert f"{path.name}:{line}:" in msg, f"{path.name}: expected line {line} in:\n{msg}"
    assert all(p.fix or "syntax" in p.message for p in ei.value.problems), "every problem says how to fix it"


def test_cycle_lists_the_loop():
    with pytest.raises(PipelineError) as ei:
        validate(BAD / "cycle.yaml")
    m = re.search(r"cycle: ([a-c](?: -> [a-c])+)", str(ei.value))
    loop = m.group(1).split(" -> ")
    assert loop[0] == loop[-1] and set(loop) == {"a", "b", "c"}


def test_python_tags_are_never_constructed(tmp_path):
    marker = tmp_path / "pwned"
    p = tmp_path / "evil.yaml"
    p.write_text(f"stages:\n  a: !!python/object/apply:os.system ['touch {marker}']\n")
    with pytest.raises(PipelineError):
        load_spec(p)
    assert not marker.exists()


def test_cli_exit_code_2_and_message_on_stderr(tmp_path):
    env = {**os.environ, "KEYPOSE_FLOW_ENTRY_POINTS": "0"}
    r = subprocess.run([sys.executable, "-m", "keypose_flow.cli", "run", str(BAD / "unknown_plugin.yaml"),
                        "--cache", str(tmp_path / "c")], capture_output=True, text=True, env=env)
    assert r.returncode == 2
    assert "unknown_plugin.yaml:6:" in r.stderr and "did you mean toy/source" in r.stderr
    assert not (tmp_path / "c" / "toy__source").exists()  # nothing ran


@pytest.mark.parametrize("text,expected", [
    ("refine.n_particles=200", ("refine", "n_particles", 200)),
    ("a.x=0.5", ("a", "x", 0.5)), ("a.flag=true", ("a", "flag", True)), ("a.s=text", ("a", "s", "text")),
    ("a.l=[1, 2]", ("a", "l", [1, 2])), ("a.n=null", ("a", "n", None)), ("a.s='3'", ("a", "s", "3")),
    ("a.s=k=v", ("a", "s", "k=v")),
])
def test_set_values_are_yaml_typed(text, expected):
    assert parse_set(text) == expected


@pytest.mark.parametrize("text", ["noequals", "nodot=3", ".p=3", "a.=3"])
def test_malformed_set_is_explained(text):
    with pytest.raises(ValueError, match="STAGE.PARAM=VALUE"):
        parse_set(text)


def test_valid_pipeline_resolves_in_topological_order(tmp_path):
    p = tmp_path / "ok.yaml"
    toys = Path(__file__).resolve().parent / "toys" / "kf_toys"
    p.write_text(f"""
plugin_paths: [{toys}]
stages:
  ev: {{uses: toy/evaluate, inputs: {{x: scale}}}}
  scale: {{uses: toy/scale, inputs: {{x: src.data}}, params: {{gain: 2}}}}
  src: {{uses: toy/source}}
""")
    pl = validate(p)
    assert pl.order == ["src", "scale", "ev"]
    assert pl.stages["scale"].params.gain == 2.0 and isinstance(pl.stages["scale"].params.gain, float)
    assert pl.stages["scale"].inputs == {"x": ("src", "data")}
    assert pl.upstream("ev") == {"src", "scale"} and pl.downstream("src") == {"scale", "ev"}


# ---------------------------------------------------------------------------- artefact views on ports
TYPED = Path(__file__).resolve().parent / "toys" / "kf_typed"


def _typed(tmp_path, stages: str):
    p = tmp_path / "p.yaml"
    p.write_text(f"plugin_paths: [{TYPED}]\nstages:\n{stages}")
    return resolve(load_spec(p), Registry(entry_points=False))


def test_matching_views_subclass_views_and_untyped_ports_resolve(tmp_path):
    pl = _typed(tmp_path, "  a: {uses: typed/make}\n  b: {uses: typed/make_counted}\n"
                          "  c: {uses: typed/double, inputs: {x: a}}\n"
                          "  d: {uses: typed/double, inputs: {x: b}}\n"      # CountedValues is a Values
                          "  e: {uses: typed/untyped, inputs: {x: a}}\n"     # untyped consumer
                          "  f: {uses: typed/double, inputs: {x: e}}\n")     # untyped producer
    assert pl.order == ["a", "b", "c", "d", "e", "f"]


def test_view_mismatch_is_reported_before_anything_runs(tmp_path):
    with pytest.raises(PipelineError) as ei:
        _typed(tmp_path, "  n: {uses: typed/labels}\n  c: {uses: typed/double, inputs: {x: n}}\n")
    (prob,) = ei.value.problems
    assert prob.line == 4 and "takes a Values artefact" in prob.message and "is a Labels" in prob.message
    assert "add a stage that produces a Values" in prob.fix


def test_bundled_stages_declare_their_views_and_resolve_rejects_a_miswired_linker(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("stages:\n  scene: {uses: source/synthetic}\n"
                 "  reg: {uses: registration/static, inputs: {scene: scene}}\n"
                 "  model: {uses: motion_model/pca}\n"
                 "  det: {uses: detector/walking_chamfer, inputs: {scene: scene, motion_model: model}}\n"
                 "  link:\n    uses: linker/viterbi\n"
                 "    inputs: {hypotheses: scene, registration: reg, scene: scene}\n")
    with pytest.raises(PipelineError) as ei:
        resolve(load_spec(p), Registry(entry_points=True))
    msg = str(ei.value)
    assert "p.yaml:8:" in msg
    assert ("input 'hypotheses' takes a Hypotheses artefact, but stage 'scene' (source/synthetic) output "
            "'scene' is a Scene") in msg
    assert "connect a stage that produces a Hypotheses: det" in msg


def test_input_view_validates_and_names_stage_port_and_field():
    import numpy as np
    import sys as _sys
    _sys.path.insert(0, str(TYPED.parent))
    try:
        from kf_typed.stages import Double
    finally:
        _sys.path.pop(0)
    assert Double().run({"x": {"values": np.arange(3)}}, None, None)["y"]["values"].tolist() == [0, 2, 4]
    with pytest.raises(ValueError, match=r"typed/double: input 'x': values artefact, field 'values': "
                                         r"expected ndarray \(n,\) float, got str"):
        Double().run({"x": {"values": np.array(["a"])}}, None, None)


# ---------------------------------------------------------------------------- parameter bounds
def test_synthetic_source_rejects_negative_fps_size_and_frames_with_lines(tmp_path):
    p = tmp_path / "p.yaml"
    p.write_text("stages:\n  scene:\n    uses: source/synthetic\n"
                 "    params: {fps: -25, person_px: -90}\n"
                 "  other: {uses: source/synthetic, params: {n_frames: -5}}\n")
    with pytest.raises(PipelineError) as ei:
        resolve(load_spec(p), Registry(entry_points=True))
    msg = str(ei.value)
    assert "p.yaml:4: stage 'scene' (source/synthetic): parameter 'fps' = -25.0 is out of range: it must be > 0" in msg
    assert "parameter 'person_px' = -90.0 is out of range: it must be > 0" in msg
    assert "p.yaml:5: stage 'other' (source/synthetic): parameter 'n_frames' = -5 is out of range: it must be >= 0" in msg
    assert "use a value > 0 (default 25.0)" in msg


def test_out_of_range_exits_2_before_running(tmp_path):
    env = {**os.environ, "KEYPOSE_FLOW_ENTRY_POINTS": "0"}
    r = subprocess.run([sys.executable, "-m", "keypose_flow.cli", "run", str(BAD / "out_of_range.yaml"),
                        "--cache", str(tmp_path / "c")], capture_output=True, text=True, env=env)
    assert r.returncode == 2
    assert "out_of_range.yaml:7:" in r.stderr and "'gain' = 0.0 is out of range" in r.stderr


def test_bounds_in_schema_and_list_items():
    from dataclasses import dataclass

    from keypose_flow.engine.params import build_params, schema_problems
    from keypose_flow.params import param

    @dataclass
    class P:
        q: float = param(0.5, "quantile", low=0, high=1)
        xs: list[float] = param(factory=lambda: [1.0], doc="positive numbers", low=0, low_open=True)
        bad: float = param(-1.0, "a default outside its own bounds", low=0)

    assert any("default of 'bad'" in m for m in schema_problems(P))
    _, probs = build_params(P, {"q": 1.5, "xs": [2.0, 0.0], "bad": 1.0})
    assert [k for k, _, _ in probs] == ["q", "xs"]
    assert "item 0.0" in probs[1][1] and "must be > 0" in probs[1][1]
    params, probs = build_params(P, {"q": 1, "xs": [3.0], "bad": 0.0})
    assert not probs and params.q == 1.0
