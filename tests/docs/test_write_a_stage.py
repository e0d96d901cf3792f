"""docs/write_a_stage.md works as written: its files are written into an empty folder, its commands run
there in order through the real CLI, and the output each command shows on the page is found in what the
command printed (numbers are free; "…" stands for anything)."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "write_a_stage.md"

pytestmark = pytest.mark.slow  # renders a small scene and starts the CLI ten times (~30 s)


def blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block, in order."""
    return [(m.group(1), m.group(2)) for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.S | re.M)]


def files_and_commands(text: str):
    """Files: blocks whose first line is ``# relative/path``. Commands: ``$ ...`` lines of console blocks,
    each with the output lines shown under it."""
    files, commands = {}, []
    for lang, body in blocks(text):
        first, _, rest = body.partition("\n")
        if lang in ("python", "yaml") and re.fullmatch(r"# [\w./-]+\.(py|yaml)", first):
            files[first[2:]] = body if lang == "python" else rest
        elif lang == "console":
            for line in body.splitlines():
                if line.startswith("$ "):
                    commands.append((line[2:], []))
                elif commands:
                    commands[-1][1].append(line)
    return files, commands


def pattern(shown: str) -> re.Pattern:
    """A shown output line as a regex: '…' matches anything, numbers match numbers, runs of spaces any
    run of spaces."""
    parts = []
    for piece in shown.split("…"):
        p = re.escape(piece)
        p = re.sub(r"\d+(?:\\\.\d+)?", r"[0-9.]+", p)
        p = re.sub(r"(?:\\ )+", r"\\s+", p)
        parts.append(p)
    return re.compile(".*".join(parts))


def test_page_structure():
    files, commands = files_and_commands(PAGE.read_text(encoding="utf-8"))
    assert set(files) == {"my_stages/brightness.py", "brightness.yaml", "tests/test_brightness.py"}
    assert [c.split()[0] for c, _ in commands][:2] == ["keypose-flow", "keypose-flow"]
    assert pattern("  scene   hit  … s").search("  scene                 hit        0.02 s")
    assert not pattern("2 stages: 2 hit in … s").search("2 stages: 1 hit, 1 ran in 0.2 s")


def test_following_the_page_from_an_empty_folder(tmp_path):
    files, commands = files_and_commands(PAGE.read_text(encoding="utf-8"))
    for rel, body in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(body, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k != "KEYPOSE_FLOW_CACHE"}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    for command, shown in commands:
        argv = command.split()
        if argv[0] == "keypose-flow":
            argv = [sys.executable, "-m", "keypose_flow.cli", *argv[1:]]
        elif argv[:3] == ["python", "-m", "pytest"]:
            argv = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *argv[3:]]
        r = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        out = r.stdout + r.stderr
        assert r.returncode == 0, f"`{command}` exited {r.returncode}:\n{out[-3000:]}"
        lines = out.splitlines()
        for s in shown:
            if s.strip() in ("", "…"):
                continue
            assert any(pattern(s).search(ln) for ln in lines), \
                f"`{command}`: the page shows {s!r}, the command printed:\n{out[-3000:]}"
