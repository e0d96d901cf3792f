"""tools/make_results.py composes a reference-style page: sections without stored numbers keep their text
(and provenance) from the current page, provenance is listed once at the end, sweep tables lose their
cache-state columns, and ``--seeds`` replaces only the rows of those seeds."""
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

OLD_PAGE = """# Results

intro

## Status

<!-- status:begin -->
hand-written
<!-- status:end -->

## Accuracy on the evaluation scenes

*Measured 2026-12-12 16:12 UTC on commit 370b129.*

| activity | scene | seeds ok |
|---|---|---|
| walking | 07_03 circle | 3/3 |

## Experiments (the paper's ablations)

*Measured 2026-12-12 16:18 UTC on commit 370b129.*

### lambda

`keypose-flow sweep pipelines/experiments/lambda.yaml` (146 s)

*Measured 2026-12-12 16:17 UTC on commit 370b129.*

| variant | refine.lam | metrics/mpjpe_mm | status | ran | hit | seconds |
|---|---|---|---|---|---|---|
| linked |  | 45.86 | ok | 0 | 12 | 0.02 |
"""


@pytest.fixture()
def mr(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("make_results_page", ROOT / "tools/make_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    docs = tmp_path / "docs"
    docs.mkdir()
    monkeypatch.setattr(mod, "DOCS", docs)
    return mod


def test_kept_sections_carry_their_numbers_and_provenance(mr, tmp_path):
    (mr.DOCS / "results.md").write_text(OLD_PAGE)
    page = mr.compose(tmp_path / "empty-cache")
    assert "hand-written" in page and "| walking | 07_03 circle | 3/3 |" in page
    body, prov = page.split("## Provenance")
    assert "370b129" not in body and "(146 s)" not in body and "| ran |" not in body
    assert "| linked |  | 45.86 |" in body
    assert "| accuracy | `python tools/make_results.py --only accuracy` | 2026-12-12 16:12 UTC, commit 370b129" in prov
    assert "| experiment lambda | `python tools/make_results.py --only experiments --experiments lambda` |" in prov
    assert "*(not run yet: `python tools/make_results.py --only timing`)*" in body
    (mr.DOCS / "results.md").write_text(page)
    assert mr.compose(tmp_path / "empty-cache") == page  # composing the composed page changes nothing


def test_rows_of_other_commits_are_listed_apart(mr, tmp_path):
    (mr.DOCS / "results.md").write_text(OLD_PAGE)
    cache = tmp_path / "cache"
    m = {"mpjpe_mm": 60.0, "root_dx_cm_mean": 2.0, "root_dy_cm_mean": 3.0, "heading_deg_mean": 3.0}
    rows = [{"activity": "walking", "scene": "07_03 circle", "seed": s, "ok": True, "wall_s": 1.0, "metrics": m,
             "measured": {"utc": "2026-12-18 01:50", "commit": c, "dirty": [], "load": 3.0}}
            for s, c in ((0, "aaaaaaa"), (1, "bbbbbbb"))]
    mr.save_section(cache, "accuracy", {"rows": rows, "quick": False,
                                        "_provenance": {"utc": "2026-12-18 02:00", "commit": "bbbbbbb", "dirty": []}})
    page = mr.compose(cache)
    prov = page.split("## Provenance")[1]
    assert "| accuracy: 07_03 s0 | `python tools/make_results.py --only accuracy` | 2026-12-18 01:50 UTC, commit aaaaaaa |" in prov
    assert "| accuracy: 07_03 s1 |" in prov and "| walking | 07_03 circle | 2/2 | 60.0 ± 0.0 |" in page


def test_merge_rows_replaces_the_seeds_measured_again(mr):
    old = [{"activity": "walking", "scene": "07_03 circle", "seed": s, "v": "old"} for s in (0, 1, 2)]
    new = [{"activity": "walking", "scene": "07_03 circle", "seed": 1, "v": "new"},
           {"activity": "golf", "scene": "64_08", "seed": 0, "v": "new"}]
    merged = mr.merge_rows(old, new)
    assert [(r["scene"], r["seed"], r["v"]) for r in merged] == [
        ("07_03 circle", 0, "old"), ("07_03 circle", 1, "new"), ("07_03 circle", 2, "old"), ("64_08", 0, "new")]


def test_sweep_tables_lose_the_cache_state_columns(mr):
    t = ["| variant | x | status | ran | hit | seconds |", "|---|---|---|---|---|---|", "| a | 1 | ok | 0 | 12 | 0.1 |"]
    assert mr._drop_run_columns(t) == ["| variant | x |", "| --- | --- |", "| a | 1 |"]
