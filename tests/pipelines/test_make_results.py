"""tools/make_results.py: its pure parts (labels, the oracle pipeline it builds, the page it composes)."""
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mr():
    spec = importlib.util.spec_from_file_location("make_results", ROOT / "tools/make_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_strip_seed(mr):
    assert mr._strip_seed("lambda_on[scene.seed=1]") == "lambda_on"
    assert mr._strip_seed("base[motion_model.components=3, scene.seed=0]") == "base[motion_model.components=3]"
    assert mr._strip_seed("plain") == "plain"


def test_oracle_spec_validates(mr, tmp_path):
    from keypose_flow.engine.runner import prepare
    for name in ("walking_eval.yaml", "golf_eval.yaml"):
        spec = mr.oracle_spec(ROOT / "pipelines" / name)
        assert "detect" not in spec["stages"] and spec["stages"]["link"]["uses"] == "oracle/track"
        prepare(spec, cache_dir=tmp_path, base_dir=ROOT / "pipelines")


def test_compose_keeps_status_and_reports_targets(mr, tmp_path, monkeypatch):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_text("old\n<!-- status:begin -->\nhand-written finding\n<!-- status:end -->\n")
    monkeypatch.setattr(mr, "DOCS", docs)
    cache = tmp_path / "cache"
    m = {"mpjpe_mm": 150.0, "mpjpe_rel_mm": 50.0, "root_dx_cm_mean": 5.0, "root_dy_cm_mean": 12.0,
         "heading_deg_mean": 4.0, "coverage": 0.9}
    rows = [{"activity": "walking", "scene": "07_03 circle", "seed": s, "ok": True, "wall_s": 1.0,
             "metrics": {**m, "mpjpe_mm": 140.0 + 20 * s}} for s in (0, 1)]
    mr.save_section(cache, "accuracy", {"rows": rows, "quick": False, "_provenance": {"utc": "x", "commit": "abc",
                                                                                       "dirty": []}})
    page = mr.compose(cache)
    assert "hand-written finding" in page and "old" not in page.split("# Results")[0]
    assert "| walking | 07_03 circle | 2/2 | 150.0 ± 10.0 |" in page
    assert "walking mpjpe_mm: 150.0 (target ≤ 120) — **not met**" in page
    assert "walking heading_deg_mean: 4.0 (target ≤ 5) — met" in page
    assert "not run yet" in page  # the other sections
    assert json.loads((cache / "results" / "accuracy.json").read_text())["rows"][1]["seed"] == 1
