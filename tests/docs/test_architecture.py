"""docs/ARCHITECTURE.md is true to the tree, and imports point down the layers it draws.

- every repository path the page names (in backticks) exists;
- every top-level module and package of ``keypose_flow/``, every engine module and every plugin kind
  folder is named on the page (a new module must be placed in a layer);
- base modules (``keypose_flow.params``, ``keypose_flow.textio``) import no other first-party module;
  core modules import neither the engine nor the plugins nor the CLI; the engine imports no other
  ``keypose_flow`` module than itself and the base, and no plugin; plugins use only the stage API of the
  engine; the CLI imports no plugin by name.
"""
from __future__ import annotations

import glob
import re

import pytest

from ._imports import ROOT, imports, module_name, python_files

PAGE = ROOT / "docs" / "ARCHITECTURE.md"
TOP = ("keypose_flow/", "plugins/", "pipelines/", "tests/", "benchmarks/", "tools/", "docs/", "examples/")


def named_paths(text: str) -> set[str]:
    """Backticked tokens that are repository paths (``plugins/<kind>/<name>.py`` becomes a glob)."""
    out = set()
    for tok in re.findall(r"`([^`\s]+)`", text):
        tok = tok.rstrip(",.;:")
        if tok.startswith(TOP) or tok in ("pyproject.toml", "setup.py"):
            out.add(tok)
    return out


def _exists(path: str) -> bool:
    pattern = re.sub(r"<[^>]+>", "*", path)
    if "{" in pattern:  # plugins/{a,b}/
        head, alts, tail = re.match(r"(.*)\{([^}]*)\}(.*)", pattern).groups()
        return all(_exists(head + a + tail) for a in alts.split(","))
    return bool(glob.glob(str(ROOT / pattern)))


def test_every_path_named_on_the_page_exists():
    missing = sorted(p for p in named_paths(PAGE.read_text(encoding="utf-8")) if not _exists(p))
    assert not missing, f"docs/ARCHITECTURE.md names paths that do not exist: {missing}"


def test_the_layout_covers_the_tree():
    names = named_paths(PAGE.read_text(encoding="utf-8"))
    expected = set()
    for p in (ROOT / "keypose_flow").iterdir():
        if p.name.startswith(("_", ".")) or p.name == "__pycache__":
            continue
        if p.is_dir():
            expected.add(f"keypose_flow/{p.name}/")
        elif p.suffix == ".py":
            expected.add(f"keypose_flow/{p.name}")
    expected |= {f"keypose_flow/engine/{p.name}" for p in (ROOT / "keypose_flow" / "engine").glob("*.py")
                 if not p.name.startswith("_")}
    expected |= {f"plugins/{p.name}/" for p in (ROOT / "plugins").iterdir()
                 if p.is_dir() and (p / "__init__.py").is_file()}
    missing = sorted(expected - names)
    assert not missing, ("docs/ARCHITECTURE.md does not place these modules/folders in a layer "
                         f"(add a row to its Layout tables): {missing}")


BASE = ("keypose_flow.params", "keypose_flow.textio")  # stdlib + PyYAML, shared by the core and the engine


def _layer(mod: str) -> str:
    if mod in BASE or mod.startswith(tuple(b + "." for b in BASE)):
        return "base"
    if mod.startswith("keypose_flow_plugins"):
        return "plugins"
    if mod == "keypose_flow.engine" or mod.startswith("keypose_flow.engine."):
        return "engine"
    if mod == "keypose_flow.cli" or mod.startswith("keypose_flow.commands"):
        return "cli"
    return "core"


def _violations() -> list[str]:
    bad = []
    for path in python_files("keypose_flow", "plugins"):
        mod = module_name(path)
        layer = _layer(mod)
        for line, name in imports(path):
            if not name.startswith(("keypose_flow.", "keypose_flow_plugins")) and name != "keypose_flow":
                continue
            target = _layer(name)
            where = f"{path.relative_to(ROOT)}:{line} imports {name}"
            if name == "keypose_flow":
                continue  # the package itself (__version__)
            if layer == "base" and target != "base":
                bad.append(f"{where} (base modules import only the stdlib and PyYAML)")
            elif layer == "core" and target not in ("core", "base"):
                bad.append(f"{where} (core must not import the {target})")
            elif layer == "engine" and target == "plugins":
                bad.append(f"{where} (the engine imports no plugin by name)")
            elif layer == "engine" and target == "core":
                bad.append(f"{where} (the engine is domain-free: of the rest it imports only {', '.join(BASE)})")
            elif layer == "plugins" and target == "engine" and not name.startswith("keypose_flow.engine.stage") \
                    and name != "keypose_flow.engine":
                bad.append(f"{where} (plugins use the stage API, keypose_flow.engine.stage)")
            elif layer == "plugins" and target == "cli":
                bad.append(f"{where} (plugins must not import the CLI)")
            elif layer == "cli" and target == "plugins":
                bad.append(f"{where} (the CLI reaches stages through the registry)")
    return bad


def test_imports_point_down_the_layers():
    bad = _violations()
    assert not bad, "imports against the layers of docs/ARCHITECTURE.md:\n" + "\n".join(bad)


@pytest.mark.parametrize("text, expected", [("see `keypose_flow/feet.py`, and `plugins/<kind>/`.",
                                             {"keypose_flow/feet.py", "plugins/<kind>/"}),
                                            ("`H_ground (T, 3, 3)` and `../shared/x`", set())])
def test_named_paths(text, expected):
    assert named_paths(text) == expected


def test_a_missing_path_is_caught():
    assert not _exists("keypose_flow/registration.py") and _exists("keypose_flow/registration/")
    assert _exists("plugins/<kind>/<name>.py") and not _exists("plugins/<kind>/nothing_here.py")


def test_every_path_named_on_the_reference_pages_exists():
    """README.md and docs/*.md (not docs/notes/, which keep history; not write_a_stage.md, whose paths are
    the reader's own folder) name only paths of today's tree."""
    pages = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").glob("*.md") if p.name != "write_a_stage.md")]
    missing = [f"{page.relative_to(ROOT)}: {p}" for page in pages
               for p in sorted(named_paths(page.read_text(encoding="utf-8"))) if not _exists(p)]
    assert not missing, "reference pages name paths that do not exist:\n" + "\n".join(missing)
