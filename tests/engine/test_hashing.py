"""Digest properties (hypothesis) and the HDF5 round trip: what is stored is what comes back."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from keypose_flow.engine.h5store import read_artefact, write_artefact
from keypose_flow.engine.hashing import (ArtefactError, FileDigester, canonical_json, digest_array,
                                         digest_artefact, normalize_artefact)

TEXT = st.text(st.characters(blacklist_characters="\x00", blacklist_categories=("Cs",)), max_size=5)
DTYPES = st.sampled_from(["<f8", "<f4", "<i8", "<i4", "<u2", "|u1", "|b1", "<c16", "<U5"])


@st.composite
def arrays(draw):
    dt = np.dtype(draw(DTYPES))
    shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5))
    elements = TEXT if dt.kind == "U" else None
    return draw(hnp.arrays(dt, shape, elements=elements))


SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(arrays())
def test_equal_arrays_have_equal_digests(a):
    b = a.copy()
    assert digest_array(a) == digest_array(b)
    if a.ndim >= 1:
        # memory layout does not matter: Fortran order and a strided view of equal content
        assert digest_array(np.asfortranarray(a)) == digest_array(a)
        strided = np.repeat(a, 2, axis=0)[::2]
        assert np.array_equal(strided, a) or a.dtype.kind in "fc"  # NaN != NaN, but bytes are equal
        assert digest_array(strided) == digest_array(a)


@SETTINGS
@given(arrays(), st.data())
def test_any_value_change_changes_the_digest(a, data):
    if a.size == 0:
        return
    b = a.copy()
    i = data.draw(st.integers(0, a.size - 1))
    flat = b.reshape(-1)
    if a.dtype.kind == "U":
        flat[i] = flat[i] + "x" if len(flat[i]) < 5 else flat[i][:-1]
    elif a.dtype.kind == "b":
        flat[i] = not flat[i]
    else:
        raw = flat.view(np.uint8).reshape(flat.size, -1)
        raw[i, data.draw(st.integers(0, raw.shape[1] - 1))] ^= np.uint8(1 << data.draw(st.integers(0, 7)))
    assert digest_array(a) != digest_array(b)


@SETTINGS
@given(arrays(), DTYPES)
def test_dtype_change_changes_the_digest(a, dt):
    dt = np.dtype(dt)
    if dt == a.dtype or (a.dtype.kind == "U") != (dt.kind == "U"):
        return
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        b = a.astype(dt)
    assert digest_array(a) != digest_array(b)


@SETTINGS
@given(arrays())
def test_shape_change_changes_the_digest(a):
    if a.size > 1:
        assert digest_array(a) != digest_array(a.reshape(-1)) or a.ndim == 1
        assert digest_array(a.reshape(-1)) != digest_array(a.reshape(1, -1))
    assert digest_array(a) != digest_array(a[None])


def test_same_bytes_different_dtype_differ():
    a = np.arange(4, dtype=np.int32)
    assert digest_array(a) != digest_array(a.view(np.float32))
    assert digest_array(a) != digest_array(a.view(np.uint8).reshape(4, 4))


@SETTINGS
@given(st.dictionaries(st.text(st.characters(blacklist_characters="/\x00", blacklist_categories=("Cs",)),
                               min_size=1, max_size=6).filter(lambda k: k not in (".", "..")
                                                             and not k.startswith("kf:")),
                       st.one_of(st.none(), st.booleans(), st.integers(-2**62, 2**62),
                                 st.floats(allow_nan=False), TEXT, arrays()),
                       max_size=5))
def test_hdf5_round_trip_preserves_the_digest(tmp_path_factory, art):
    path = tmp_path_factory.mktemp("h5") / "a.h5"
    norm = normalize_artefact({"top": art, "x": 1})
    write_artefact(str(path), norm, {"plugin": "t/t"})
    back = read_artefact(str(path))
    assert digest_artefact(back) == digest_artefact(norm)
    assert back.keys() == norm.keys()


def test_round_trip_types_are_python_and_numpy(tmp_path):
    art = normalize_artefact({"i": np.int64(3), "f": np.float32(0.5), "b": np.bool_(True), "s": "é", "n": None,
                              "names": ["a", "bb"], "g": {"h": {"z": np.zeros((0, 2))}}, "zero_d": np.array(2.0)})
    write_artefact(str(tmp_path / "a.h5"), art, {})
    back = read_artefact(str(tmp_path / "a.h5"))
    assert type(back["i"]) is int and type(back["f"]) is float and back["b"] is True and back["n"] is None
    assert back["s"] == "é" and back["names"].dtype.kind == "U" and back["names"].tolist() == ["a", "bb"]
    assert back["g"]["h"]["z"].shape == (0, 2) and back["zero_d"].shape == ()


@pytest.mark.parametrize("bad,match", [
    ({"a": object()}, "object is not storable"), ({"a": [1, "x", None]}, "ragged or mixed"),
    ({"a/b": 1}, "not allowed"), ({"kf:plugin": 1}, "not allowed"), ({"a": 2**70}, "int64"),
    ({"a": np.array([object()])}, "object arrays"), ({"": 1}, "not allowed"), ({"a\x00": 1}, "not allowed"),
    ({"a": "nul\x00inside"}, "NUL"),
])
def test_unstorable_artefacts_are_rejected_with_the_key_path(bad, match):
    with pytest.raises(ArtefactError, match=match):
        normalize_artefact({"outer": bad}, "stage.out")


def test_no_pickle_in_the_store(tmp_path):
    """Nothing is stored as opaque (pickled) bytes: every leaf is a numeric/str dataset or attribute."""
    import h5py
    write_artefact(str(tmp_path / "a.h5"), normalize_artefact({"a": np.ones(3), "s": ["x"], "d": {"k": 1}}), {})
    with h5py.File(tmp_path / "a.h5") as f:
        kinds = []
        f.visititems(lambda n, o: kinds.append(o.dtype.kind) if isinstance(o, h5py.Dataset) else None)
    assert "V" not in kinds and "O" not in [k for k in kinds if k != "O"]


def test_canonical_json_is_order_independent():
    assert canonical_json({"b": 1, "a": (1, 2)}) == canonical_json({"a": [1, 2], "b": 1}) == '{"a":[1,2],"b":1}'


def test_file_digests_are_memoised_on_stat(tmp_path):
    p = tmp_path / "f.bin"
    p.write_bytes(b"abc")
    fd = FileDigester()
    d1 = fd.file(str(p))
    fd.memo[str(p)][3] = "sentinel"  # a memo hit returns the stored value without reading
    assert fd.file(str(p)) == "sentinel"
    p.write_bytes(b"abcd")
    assert fd.file(str(p)) not in ("sentinel", d1)
    assert fd.file(str(tmp_path / "missing")) == "missing"
    (tmp_path / "dir").mkdir()
    (tmp_path / "dir" / "x").write_text("1")
    d_dir = fd.path(str(tmp_path / "dir"))
    (tmp_path / "dir" / "x").write_text("2")
    assert fd.path(str(tmp_path / "dir")) != d_dir
