"""benchmarks/chain_choice.py --margins: the stored chain choices judged, and what a warning threshold warns."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load():
    """benchmarks/chain_choice.py as a module. It puts benchmarks/ on sys.path when imported (for its
    ``import stress``); the path is put back afterwards, or ``refine`` would name benchmarks/refine.py for the
    rest of the session (and joblib's workers could no longer unpickle tests/refine's functions)."""
    saved = list(sys.path)
    try:
        spec = importlib.util.spec_from_file_location("chain_choice_bench", ROOT / "benchmarks" / "chain_choice.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path[:] = saved
    return mod


@pytest.fixture(scope="module")
def cc():
    return _load()


def test_loading_the_benchmark_leaves_sys_path_as_it_was():
    before = list(sys.path)
    _load()
    assert sys.path == before


def _row(name, split, margin, z, cues, ok=True, lost=False):
    return {"name": name, "split": split, "chain_ok": ok and not lost, "lost": lost, "chain_choice": "kept",
            "chain_margin": margin, "chain_margin_z": z, "chain_cues_disagree": cues, "warned_lr": False}


def test_a_choice_warns_on_each_of_its_three_rules_alone(cc):
    assert cc.would_warn(_row("w00", "test", 0.10, 5.0, False), margin=0.15, z=1.0, cues=True)       # margin
    assert not cc.would_warn(_row("w00", "test", 0.10, 5.0, False), margin=0.05, z=1.0, cues=True)
    assert cc.would_warn(_row("w00", "test", 0.50, 0.8, False), margin=0.15, z=1.0, cues=True)       # z
    assert cc.would_warn(_row("w00", "test", 0.50, float("nan"), False), margin=0.15, z=0.0, cues=True)  # too few
    assert cc.would_warn(_row("w00", "test", 0.50, 5.0, True), margin=0.15, z=1.0, cues=True)        # cues
    assert not cc.would_warn(_row("w00", "test", 0.50, 5.0, True), margin=0.15, z=1.0, cues=False)
    # a winner kept against better evidence (negative margin) warns at any margin threshold >= 0
    assert cc.would_warn(_row("w00", "test", -0.06, -0.9, False), margin=0.0, z=0.0, cues=False)
    # no runner-up (margin and z NaN): ChainChoice.ambiguous is False, so the replay must not count a warning
    assert not cc.would_warn(_row("w00", "test", float("nan"), float("nan"), True), margin=0.15, z=1.0, cues=True)


def test_the_margin_table_counts_wrong_chains_warned_and_silent_and_false_alarms(cc):
    rows = [_row("w05_x", "test", 0.118, 2.4, True), _row("w30_x", "test", -0.059, -0.85, True, ok=False),
            _row("w02_x", "test", 0.226, 2.4, False), _row("w29_x", "test", 0.01, 0.1, False, lost=True),
            _row("w35_x", "train", 0.11, 1.5, False)]
    text = cc.margin_table(rows, margins=(0.05, 0.15), zs=(1.0,))
    lines = text.splitlines()
    # sorted by margin, the lost track listed but judged lost
    assert [ln.split("|")[1].strip() for ln in lines[2:7]] == ["w30_x", "w29_x", "w35_x", "w05_x", "w02_x"]
    assert "| lost |" in lines[3]

    def cell(margin, cues, split):
        ln = next(ln for ln in lines if ln.startswith(f"| {margin} | 1 | {cues} |"))
        c = [c.strip() for c in ln.split("|")[4:10]]
        return c[:3] if split == "test" else c[3:]
    assert cell("0.15", "on", "test") == ["1 w30", "0", "1 w05"]
    assert cell("0.05", "off", "test") == ["1 w30", "0", "0"]
    assert cell("0.15", "off", "train") == ["0", "0", "1 w35"]
    assert cell("0.05", "off", "train") == ["0", "0", "0"]


def test_the_margin_plot_is_written(cc, tmp_path):
    pytest.importorskip("matplotlib")
    rows = [_row("w05_x", "test", 0.118, 2.4, True), _row("w30_x", "test", -0.059, float("nan"), True, ok=False)]
    out = tmp_path / "m.png"
    cc.margin_plot(rows, str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
