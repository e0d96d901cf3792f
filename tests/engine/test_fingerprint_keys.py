"""Cache keys follow what a stage's code uses: a name re-exported by a package's ``__init__`` depends on
the module it comes from, not on every module the ``__init__`` imports (speed, issue 18)."""
from __future__ import annotations

import sys

import pytest

from keypose_flow.engine.fingerprint import Fingerprinter


@pytest.fixture
def pkg(tmp_path, monkeypatch):
    root = tmp_path / "kpfkeys"
    root.mkdir()
    (root / "__init__.py").write_text("from .a import A\nfrom .b import B as Bee\nfrom .c import C\n"
                                      "def helper():\n    return 1\nC = 3\n")
    (root / "a.py").write_text("from .common import K\nclass A:\n    k = K\n")
    (root / "b.py").write_text("class B:\n    pass\n")
    (root / "c.py").write_text("C = 1\n")
    (root / "common.py").write_text("K = 1\n")
    (tmp_path / "kpfuser_a.py").write_text("from kpfkeys import A\n")
    (tmp_path / "kpfuser_bee.py").write_text("from kpfkeys import Bee\n")
    (tmp_path / "kpfuser_helper.py").write_text("from kpfkeys import helper\n")
    (tmp_path / "kpfuser_rebound.py").write_text("from kpfkeys import C\n")
    (tmp_path / "kpfuser_whole.py").write_text("import kpfkeys\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield root
    for m in [m for m in sys.modules if m.startswith(("kpfkeys", "kpfuser"))]:
        del sys.modules[m]


def fp(mod):
    return Fingerprinter(first_party=["kpfkeys", mod.split(".")[0]]).fingerprint(mod)


def test_a_reexported_name_depends_on_its_module_and_the_init_only(pkg):
    got = fp("kpfuser_a")
    assert set(got) == {"kpfuser_a", "kpfkeys", "kpfkeys.a", "kpfkeys.common"}
    assert set(fp("kpfuser_bee")) == {"kpfuser_bee", "kpfkeys", "kpfkeys.b"}     # `as` names too
    # a sibling's change keeps the key; the module's own, its imports' and the __init__'s change it
    (pkg / "b.py").write_text("class B:\n    x = 2\n")
    assert fp("kpfuser_a") == got
    for f, text in (("common.py", "K = 2\n"), ("__init__.py", "from .a import A\nfrom .b import B as Bee\n")):
        before = fp("kpfuser_a")
        (pkg / f).write_text(text)
        assert fp("kpfuser_a") != before, f


def test_names_the_init_defines_or_rebinds_and_plain_imports_depend_on_everything(pkg):
    whole = {"kpfkeys", "kpfkeys.a", "kpfkeys.b", "kpfkeys.c", "kpfkeys.common"}
    assert set(fp("kpfuser_helper")) == whole | {"kpfuser_helper"}
    assert set(fp("kpfuser_rebound")) == whole | {"kpfuser_rebound"}
    assert set(fp("kpfuser_whole")) == whole | {"kpfuser_whole"}


def test_import_cycles_between_packages_terminate(tmp_path, monkeypatch):
    for name, other in (("kpfcyc1", "kpfcyc2"), ("kpfcyc2", "kpfcyc1")):
        d = tmp_path / name
        d.mkdir()
        (d / "__init__.py").write_text(f"from {other} import X\nfrom .m import Y\n")
        (d / "m.py").write_text("Y = 1\nX = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    got = Fingerprinter(first_party=["kpfcyc1", "kpfcyc2"]).fingerprint("kpfcyc1")
    assert {"kpfcyc1", "kpfcyc2", "kpfcyc1.m"} <= set(got)
    assert all(v != "unlocatable" for v in got.values())


def test_a_stage_that_does_not_use_poses_keeps_its_key_when_poses_changes():
    """The detector stage imports Hypotheses, Scene … from keypose_flow.artefacts, not Poses."""
    got = Fingerprinter().fingerprint("keypose_flow_plugins.detector.chamfer")
    assert "keypose_flow.artefacts.scene" in got and "keypose_flow.artefacts" in got
    assert "keypose_flow.artefacts.poses" not in got


def test_the_memo_keeps_the_reexports_and_old_records_are_recomputed(pkg):
    memo: dict = {}
    first = Fingerprinter(first_party=["kpfkeys"], memo=memo).fingerprint("kpfuser_a")
    init = str(pkg / "__init__.py")
    assert memo[init][6]["A"] == ["kpfkeys.a", "A"] and len(memo[init]) == 8
    assert Fingerprinter(first_party=["kpfkeys"], memo=memo).fingerprint("kpfuser_a") == first
    # a record of the previous rule (6 fields, every import of the __init__ a dependency) is not trusted
    old = {p: r[:4] + [sorted(set(r[4]) | {"kpfkeys.b"}), r[5]] for p, r in memo.items()}
    assert Fingerprinter(first_party=["kpfkeys"], memo=old).fingerprint("kpfuser_a") == first


def test_the_placement_stage_does_not_take_the_refiner_into_its_key():
    """placement/ground_contact needs only the candidate chains' group names (keypose_flow.chain_groups):
    importing them from keypose_flow.refine.chains made any edit of the refiner's code (objective,
    likelihood, optimisers) re-run the placement and everything after it."""
    got = Fingerprinter().fingerprint("keypose_flow_plugins.placement.ground_contact")
    assert "keypose_flow.chain_groups" in got
    refiner = {"keypose_flow.refine.chains", "keypose_flow.refine.objective", "keypose_flow.refine.optimize",
               "keypose_flow.refine.likelihood", "keypose_flow.refine.windows"}
    assert not refiner & set(got), sorted(refiner & set(got))


def test_the_chain_groups_are_the_refiners():
    from keypose_flow.chain_groups import SAME_DETECTIONS as leaf
    from keypose_flow.refine.chains import MIRROR_OF, SAME_DETECTIONS
    assert SAME_DETECTIONS is leaf
    for base, names in leaf.items():
        assert names[0] == base and MIRROR_OF[base] in names
