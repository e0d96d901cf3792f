"""Bad inputs read defensively: encodings, non-regular files, YAML bombs, input errors vs stage bugs,
and a failed stage that does not stop the stages independent of it."""
from __future__ import annotations

import os

import pytest

from keypose_flow.cli import main
from keypose_flow.engine.errors import PipelineError
from keypose_flow.engine.registry import Registry
from keypose_flow.engine.spec import load_spec
from keypose_flow.textio import InputError, load_yaml, read_text, short

from conftest import TOY_PKG, write_pipeline

BOMB = "".join(f"{c}: &{c} [" + ",".join([f"*{p}"] * 9) + "]\n" for p, c in zip("abcdefgh", "bcdefghi"))
BOMB = "a: &a [x,x,x,x,x,x,x,x,x]\n" + BOMB


@pytest.mark.parametrize("data,frag", [
    ("name: caf\xe9\nstages: {}\n".encode("latin-1"), "looks Latin-1"),
    ("stages: {}\n".encode("utf-16"), "UTF-16-encoded"),
    ("stages: {}\n".encode("utf-32"), "UTF-32-encoded"),
    (bytes(range(256)) * 4, "binary"),
    (b"stages:\x00\n", "binary"),
])
def test_encodings_are_named(tmp_path, data, frag):
    p = tmp_path / "p.yaml"
    p.write_bytes(data)
    with pytest.raises(PipelineError) as ei:
        load_spec(p)
    assert frag in str(ei.value) and "fix:" in str(ei.value)


def test_non_regular_files_are_refused_without_hanging(tmp_path):
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)
    for path, frag in ((fifo, "FIFO"), ("/dev/zero", "device"), (tmp_path, "folder")):
        with pytest.raises(PipelineError) as ei:
            load_spec(path)
        assert frag in str(ei.value)


def test_size_limit(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text("# " + "x" * 100 + "\n")
    with pytest.raises(InputError, match="more than the limit"):
        read_text(p, max_bytes=50)


def test_yaml_bombs_are_bounded_everywhere(tmp_path):
    with pytest.raises(InputError, match="billion laughs"):
        load_yaml(BOMB + "z: *i\n")
    with pytest.raises(InputError, match="recursive"):
        load_yaml("a: &a [1, *a]\n")
    with pytest.raises(InputError, match="nesting"):
        load_yaml("[" * 500 + "]" * 500)
    p = tmp_path / "p.yaml"
    p.write_text(BOMB + f"name: *i\nplugin_paths: [{TOY_PKG}]\nstages:\n  s: {{uses: toy/source}}\n")
    with pytest.raises(PipelineError, match="billion laughs"):
        load_spec(p)


def test_set_bomb_and_huge_list_param_are_short_errors(tmp_path, capsys):
    p = write_pipeline(tmp_path / "p.yaml", {"s": {"uses": "toy/reader"}})
    bomb = "[&a [1,1,1,1,1,1,1,1,1,1], &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a], &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b], " \
           "&d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c], &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d], [*e,*e,*e,*e,*e,*e,*e,*e,*e,*e]]"
    assert main(["dag", str(p), "--set", f"s.tags={bomb}"]) == 2
    err = capsys.readouterr().err
    assert "billion laughs" in err and len(err) < 2000
    assert main(["dag", str(p), "--set", "s.tags=[" + ",".join(["1"] * 20000) + "]"]) == 2
    assert len(capsys.readouterr().err) < 3000


def test_short_reprs():
    assert len(short("x" * 10**6)) <= 80
    assert "(100000 items)" in short(list(range(100000)))


def test_failed_stage_does_not_stop_independent_ones(run, toys):
    r = run({"src": {"uses": "toy/source"},
             "boom": {"uses": "toy/fail", "inputs": {"x": "src"}},
             "after": {"uses": "toy/scale", "inputs": {"x": "boom"}},
             "later": {"uses": "toy/scale", "inputs": {"x": "after"}},
             "other": {"uses": "toy/scale", "inputs": {"x": "src"}},
             "ev": {"uses": "toy/evaluate", "inputs": {"x": "other"}}}, registry=Registry(entry_points=False))
    assert not r.ok and r.failures == ["boom"]
    assert r.records["other"].status == "ran" and r.records["ev"].status == "ran"
    assert r.records["after"].status == "skipped" and r.records["later"].blocked_by == ["boom"]
    assert r.skipped_because() == {"boom": ["after", "later"]}
    assert not r.input_errors_only


@pytest.mark.parametrize("jobs", [1, 2])
def test_cli_lists_failures_and_skips(tmp_path, capsys, toys, jobs):
    p = write_pipeline(tmp_path / "p.yaml", {
        "src": {"uses": "toy/source"}, "boom": {"uses": "toy/fail", "inputs": {"x": "src"}},
        "after": {"uses": "toy/scale", "inputs": {"x": "boom"}}, "other": {"uses": "toy/scale", "inputs": {"x": "src"}}})
    os.environ["KEYPOSE_FLOW_ENTRY_POINTS"] = "0"
    try:
        assert main(["run", str(p), "--cache", str(tmp_path / "c"), "--jobs", str(jobs)]) == 1
    finally:
        del os.environ["KEYPOSE_FLOW_ENTRY_POINTS"]
    cap = capsys.readouterr()
    assert "skipped because boom failed: after" in cap.err and "--from boom" in cap.err
    assert "other" in cap.out


def test_missing_source_file_is_an_input_error(tmp_path, capsys, toys):
    p = write_pipeline(tmp_path / "p.yaml", {"r": {"uses": "toy/reader", "params": {"path": str(tmp_path / "no.txt")}}})
    os.environ["KEYPOSE_FLOW_ENTRY_POINTS"] = "0"
    try:
        code = main(["run", str(p), "--cache", str(tmp_path / "c")])
    finally:
        del os.environ["KEYPOSE_FLOW_ENTRY_POINTS"]
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and "resume" not in err


@pytest.mark.parametrize("command", [["status"], ["run", "--dry-run"]])
def test_planning_commands_report_input_errors_like_run(tmp_path, capsys, toys, command):
    """status and --dry-run compute every key: a missing source file is exit 2 there too, not 'would run'."""
    p = write_pipeline(tmp_path / "p.yaml", {"r": {"uses": "toy/reader", "params": {"path": str(tmp_path / "no.txt")}}})
    os.environ["KEYPOSE_FLOW_ENTRY_POINTS"] = "0"
    try:
        code = main([command[0], str(p), *command[1:], "--cache", str(tmp_path / "c")])
    finally:
        del os.environ["KEYPOSE_FLOW_ENTRY_POINTS"]
    err = capsys.readouterr().err
    assert code == 2 and "no.txt" in err and "Traceback" not in err
    assert not (tmp_path / "c" / "toy__reader").exists()
