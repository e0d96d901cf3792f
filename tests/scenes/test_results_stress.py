"""tools/make_results.py's stress section: the --json files of benchmarks/stress.py become the page's
distributions, targets, golf per-elevation table and per-scene fold-out, with their commands and commits in
the provenance table; a later compose without stored numbers keeps them."""
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture()
def mr(tmp_path, monkeypatch):
    spec = importlib.util.spec_from_file_location("make_results_stress", ROOT / "tools/make_results.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    docs = tmp_path / "docs"
    docs.mkdir()
    monkeypatch.setattr(mod, "DOCS", docs)
    (docs / "results.md").write_text("# Results\n\n## Status\n\n<!-- status:begin -->\nhand\n<!-- status:end -->\n")
    return mod


def _walk_row(i, split, mp, ok=True):
    return {"name": f"w{i:02d}_x", "split": split, "status": "ok", "mpjpe_mm": mp, "mpjpe_rel_mm": mp / 2,
            "mpjpe_cov_mm": mp, "root_dx_cm": 1.0, "root_dy_cm": 2.0, "heading_deg": 3.0, "coverage": 1.0,
            "chain_ok": ok, "mirror": not ok, "silent_mirror": not ok, "warned_lr": False, "lost": False,
            "cause": "ok" if ok else "mirror", "camera": "follow", "direction": "side", "person_px": 90.0,
            "warnings": []}


def _json(path, act, rows, commit):
    meta = {"activity": act, "commit": commit, "n": len(rows), "utc": "2026-12-18 04:20",
            "command": f"python benchmarks/stress.py --activity {act}", "load_start": 8.5, "load_end": 9.1}
    path.write_text(json.dumps({"meta": meta, "rows": rows}))
    return str(path)


def test_stress_section_from_harness_json(mr, tmp_path):
    walk = [_walk_row(i, "test", 60.0 + 10 * i) for i in range(10)] + [_walk_row(10, "test", 400.0, ok=False)]
    walk += [_walk_row(40, "train", 90.0)]
    golf = [{"name": "g00_64_08", "split": "test", "status": "ok", "mpjpe_mm": 70.0, "mpjpe_cov_mm": 70.0,
             "coverage": 1.0, "depth_cm": 4.0, "heading_deg": 5.0, "elevation_deg": 10.0, "distance": 6.0,
             "direction": "left", "cause": "ok", "warnings": []}]
    files = [_json(tmp_path / "w.json", "walking", walk, "aaaaaaa"), _json(tmp_path / "g.json", "golf", golf, "bbbbbbb")]
    cache = tmp_path / "cache"
    assert mr.main(["--only", "stress", "--stress-json", *files, "--cache", str(cache), "--docs", str(mr.DOCS)]) == 0
    page = (mr.DOCS / "results.md").read_text()
    body, prov = page.split("## Provenance")
    assert "## Stress worlds (scenes not tuned on)" in body and "### Walking" in body and "### Golf" in body
    assert "| chain correct | 10/11 (91 %) | >= 95 % | NO |" in body
    assert "| silent mirrors | 1 | 0 | NO |" in body
    assert "| MPJPE all frames mean mm | 70.0 | <= 80 | yes |" in body
    assert "Per camera elevation:" in body and "| test | 5-15 | 1 | 70.0 |" in body
    assert "| w10_x | test | MIRROR silent |" in body            # the per-scene fold-out
    assert "| stress walking | `python benchmarks/stress.py --activity walking` | 2026-12-18 04:20 UTC, commit " \
           "aaaaaaa (load 8.5–9.1) |" in prov
    assert "| stress golf |" in prov and "bbbbbbb" in prov
    # one activity measured again: the other keeps its stored numbers
    walk2 = [_walk_row(i, "test", 50.0) for i in range(20)]
    f2 = _json(tmp_path / "w2.json", "walking", walk2, "ccccccc")
    assert mr.main(["--only", "stress", "--stress-json", f2, "--cache", str(cache), "--docs", str(mr.DOCS)]) == 0
    page2 = (mr.DOCS / "results.md").read_text()
    assert "| chain correct | 20/20 (100 %) | >= 95 % | yes |" in page2 and "bbbbbbb" in page2 and "aaaaaaa" not in page2
    # composed again without stored numbers (another checkout): the section and its provenance are kept
    assert mr.compose(tmp_path / "empty") == page2
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(SystemExit, match="not a --json file"):
        mr.section_stress(cache, False, [str(bad)])


def test_one_activity_keeps_the_other_from_the_page_whatever_the_cache(mr, tmp_path):
    """``--only stress --stress-json walk.json`` in a checkout whose cache holds no stress numbers (or
    another run's) keeps the page's golf subsection and its provenance row."""
    golf = [{"name": "g00_64_08", "split": "test", "status": "ok", "mpjpe_mm": 70.0, "mpjpe_cov_mm": 70.0,
             "coverage": 1.0, "depth_cm": 4.0, "heading_deg": 5.0, "elevation_deg": 10.0, "distance": 6.0,
             "direction": "left", "cause": "ok", "warnings": []}]
    walk = [_walk_row(i, "test", 60.0) for i in range(4)]
    both = [_json(tmp_path / "w.json", "walking", walk, "aaaaaaa"), _json(tmp_path / "g.json", "golf", golf, "bbbbbbb")]
    assert mr.main(["--only", "stress", "--stress-json", *both, "--cache", str(tmp_path / "c1"),
                    "--docs", str(mr.DOCS)]) == 0
    page = (mr.DOCS / "results.md").read_text()
    golf_part = page.split("### Golf", 1)[1].split("## Diagnostic", 1)[0].split("## Provenance", 1)[0]
    walk2 = [_walk_row(i, "test", 50.0) for i in range(20)]
    f2 = _json(tmp_path / "w2.json", "walking", walk2, "ccccccc")
    for cache in ("c2", "c1"):          # a fresh cache, and the cache that holds the first run's walking
        assert mr.main(["--only", "stress", "--stress-json", f2, "--cache", str(tmp_path / cache),
                        "--docs", str(mr.DOCS)]) == 0
        page2 = (mr.DOCS / "results.md").read_text()
        body, prov = page2.split("## Provenance")
        assert "### Golf" in body and golf_part in page2
        assert "| chain correct | 20/20 (100 %) | >= 95 % | yes |" in body
        assert "| stress golf |" in prov and "bbbbbbb" in prov and "ccccccc" in prov and "aaaaaaa" not in prov
        assert body.index("### Walking") < body.index("### Golf")
    # golf alone afterwards: the walking subsection measured from ccccccc stays
    g2 = _json(tmp_path / "g2.json", "golf", [{**golf[0], "mpjpe_mm": 90.0}], "ddddddd")
    assert mr.main(["--only", "stress", "--stress-json", g2, "--cache", str(tmp_path / "c3"), "--docs", str(mr.DOCS)]) == 0
    page3 = (mr.DOCS / "results.md").read_text()
    assert "| chain correct | 20/20 (100 %) | >= 95 % | yes |" in page3 and "ccccccc" in page3
    assert "ddddddd" in page3 and "bbbbbbb" not in page3 and "| MPJPE all frames mean mm | 90.0 | <= 80 | NO |" in page3
