"""keypose_flow.lazy: a stand-in imports its module at the first attribute access, then behaves as it."""
from __future__ import annotations

import pickle
import sys
import threading

import pytest

from keypose_flow.lazy import LazyModule


@pytest.fixture
def slow_module(tmp_path, monkeypatch):
    """A module that counts how often it was executed."""
    (tmp_path / "kpf_lazy_probe.py").write_text(
        "import time\nimport builtins\n"
        "builtins.kpf_lazy_runs = getattr(builtins, 'kpf_lazy_runs', 0) + 1\n"
        "time.sleep(0.05)\nVALUE = 42\ndef twice(x):\n    return 2 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import builtins
    builtins.kpf_lazy_runs = 0
    yield "kpf_lazy_probe"
    sys.modules.pop("kpf_lazy_probe", None)
    del builtins.kpf_lazy_runs


def test_imports_at_first_access_only(slow_module):
    import builtins
    m = LazyModule(slow_module)
    assert slow_module not in sys.modules and builtins.kpf_lazy_runs == 0
    assert m.twice(4) == 8 and m.VALUE == 42
    assert sys.modules[slow_module].twice is m.twice       # the real module's objects
    assert "twice" in vars(m)                               # kept: later look-ups skip __getattr__
    assert builtins.kpf_lazy_runs == 1
    assert not hasattr(m, "missing") and "missing" not in vars(m)
    with pytest.raises(AttributeError):
        m.missing


def test_dunder_lookups_do_not_import(slow_module):
    m = LazyModule(slow_module)
    assert not hasattr(m, "__deepcopy__") and not hasattr(m, "__array__")
    assert slow_module not in sys.modules
    assert "kpf_lazy_probe" in repr(m)


def test_first_access_from_many_threads_imports_once(slow_module):
    import builtins
    m = LazyModule(slow_module)
    out, errors = [], []

    def use():
        try:
            out.append(m.twice(m.VALUE))
        except Exception as e:      # noqa: BLE001 - the test reports any failure
            errors.append(e)

    threads = [threading.Thread(target=use) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and out == [84] * 8 and builtins.kpf_lazy_runs == 1


def test_pickles_as_its_name(slow_module):
    m = LazyModule(slow_module)
    m2 = pickle.loads(pickle.dumps(m))
    assert isinstance(m2, LazyModule) and m2.VALUE == 42


def test_the_shipped_stand_ins_are_the_libraries():
    from keypose_flow.lazy import cv2, h5py
    import cv2 as real_cv2
    import h5py as real_h5py
    assert cv2.resize is real_cv2.resize and cv2.INTER_LINEAR == real_cv2.INTER_LINEAR
    assert h5py.File is real_h5py.File
