"""Long clips in bounded memory (issue 18, item 3): lazy arrays, spools, chunked storage, and stages
that give the same output digest on a lazily read scene as on the in-memory one."""
from __future__ import annotations

import pickle

import numpy as np
import pytest

from keypose_flow.engine import h5store
from keypose_flow.engine.arrays import ArraySpool, LazyArray, is_lazy, iter_blocks
from keypose_flow.engine.hashing import digest_array, digest_artefact, normalize_artefact
from keypose_flow.engine.stage import Context


def _clip(T=37, H=18, W=22, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, (T, H, W, 3), dtype=np.uint8)


def _spooled(tmp_path, frames, chunk_len=5, name="s.h5"):
    sp = ArraySpool(tmp_path / name, frames.shape, frames.dtype, chunk_len=chunk_len)
    for t in range(len(frames)):
        sp[t] = frames[t]
    return sp.finish()


def test_a_clip_written_and_read_in_chunks_gives_the_same_frames(tmp_path):
    F = _clip()
    la = _spooled(tmp_path, F)
    assert isinstance(la, LazyArray) and is_lazy(la) and not is_lazy(F)
    assert la.shape == F.shape and la.dtype == F.dtype and len(la) == len(F) and la.ndim == 4
    assert la.chunk_len == 5
    np.testing.assert_array_equal(np.asarray(la), F)
    for idx in [3, -1, slice(4, 17), slice(None, None, 4), slice(30, 2, -3), slice(8, 8),
                (5, slice(2, 9), 1), (Ellipsis, 0), [9, 2, 2, 36], np.array([[1, 0], [4, 4]]),
                np.arange(len(F)) % 3 == 0, (slice(1, 30, 7), 3, 4, 2)]:
        np.testing.assert_array_equal(la[idx], F[idx], err_msg=str(idx))
    blocks = list(la.iter_chunks())
    assert [s for s, _ in blocks] == list(range(0, len(F), 5))
    np.testing.assert_array_equal(np.concatenate([b for _, b in blocks]), F)
    np.testing.assert_array_equal(np.stack(list(la)), F)
    np.testing.assert_array_equal(np.concatenate([b for _, b in iter_blocks(F, 6)]), F)
    with pytest.raises(IndexError):
        la[len(F)]
    back = pickle.loads(pickle.dumps(la))     # a worker process opens the file itself
    assert back.path == la.path and back.name == la.name
    np.testing.assert_array_equal(back[7], F[7])


def test_spool_partial_writes_in_order_and_out_of_order(tmp_path):
    """The synthetic source writes masks by sub-window (``mask[i, v0:v1, u0:u1] = m``); rows never
    written read as the fill value; a write behind the current chunk is still kept."""
    T, H, W = 23, 9, 11
    M = np.zeros((T, H, W), bool)
    sp = ArraySpool(tmp_path / "m.h5", M.shape, bool, chunk_len=4)
    for t in range(0, T, 2):
        M[t, 2:5, t % 7: t % 7 + 3] = True
        sp[t, 2:5, t % 7: t % 7 + 3] = M[t, 2:5, t % 7: t % 7 + 3]
        np.testing.assert_array_equal(sp[t], M[t])
    M[1, 0, 0] = True
    sp[1, 0, 0] = True                        # behind the current chunk: read-modify-write
    sp[20:23] = M[20:23]
    la = sp.finish()
    np.testing.assert_array_equal(np.asarray(la), M)
    with pytest.raises(ValueError, match="after finish"):
        sp[0] = M[0]


def test_lazy_digest_equals_the_in_memory_digest(tmp_path):
    F = _clip(T=41)
    M = np.random.default_rng(1).random((41, 18, 22)) > 0.5
    lf, lm = _spooled(tmp_path, F), _spooled(tmp_path, M, chunk_len=7, name="m.h5")
    assert digest_array(lf) == digest_array(F) and digest_array(lm) == digest_array(M)
    mem = normalize_artefact({"frames": F, "g": {"mask": M, "fps": 25.0}})
    lazy = normalize_artefact({"frames": lf, "g": {"mask": lm, "fps": 25.0}})
    assert digest_artefact(lazy) == digest_artefact(mem)
    assert digest_artefact(normalize_artefact({"frames": F[:-1]})) != \
        digest_artefact(normalize_artefact({"frames": lf}))


@pytest.mark.parametrize("source", ["ndarray", "lazy"])
def test_store_writes_large_arrays_in_chunks_and_loads_them_lazily(tmp_path, monkeypatch, source):
    F = _clip(T=30)
    small = np.arange(12.0).reshape(4, 3)
    val = F if source == "ndarray" else _spooled(tmp_path, F)
    art = normalize_artefact({"frames": val, "H": small, "n": 3})
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", str(F.nbytes / 2 ** 20 * 0.9))
    p = tmp_path / "a.h5"
    h5store.write_artefact(str(p), art, {"plugin": "x"})
    back = h5store.read_artefact(str(p))
    assert isinstance(back["frames"], LazyArray) and isinstance(back["H"], np.ndarray)
    assert digest_artefact(normalize_artefact(back)) == digest_artefact(normalize_artefact({"frames": F, "H": small,
                                                                                           "n": 3}))
    eager = h5store.read_artefact(str(p), lazy=False)
    assert isinstance(eager["frames"], np.ndarray)
    np.testing.assert_array_equal(eager["frames"], F)
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "1000")       # above the threshold: in memory, as before
    assert isinstance(h5store.read_artefact(str(p))["frames"], np.ndarray)


def test_context_allocates_ndarrays_below_the_threshold_and_spools_above(tmp_path, monkeypatch):
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "0.01")
    ctx = Context("s", scratch_dir=str(tmp_path / "scratch"))
    small = ctx.allocate((2, 4, 4), np.uint8)
    big = ctx.allocate((40, 30, 30), np.uint8, fill=7)
    assert isinstance(small, np.ndarray) and isinstance(big, ArraySpool)
    assert (np.asarray(big) == 7).all()
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "64")
    assert isinstance(Context("s").allocate((40, 30, 30), np.uint8), np.ndarray)


def test_lazy_scene_view_stays_lazy(tmp_path):
    from keypose_flow.artefacts import Scene
    F = _clip()
    la = _spooled(tmp_path, F)
    sc = Scene.of_frames(la)
    assert sc.frames is la and sc.n_frames == len(F) and (sc.width, sc.height) == (F.shape[2], F.shape[1])
    view = Scene.from_artefact(sc.to_artefact())
    assert view.frames is la


def _moving_clip(T=26, H=40, W=48, seed=3):
    """A textured background sliding 1 px per frame, a dark square walking across it."""
    rng = np.random.default_rng(seed)
    world = rng.integers(40, 220, (H, W + T + 4, 3), dtype=np.uint8)
    F = np.stack([world[:, t:t + W] for t in range(T)]).copy()
    for t in range(T):
        F[t, 10:22, (t * 1) % (W - 10):(t * 1) % (W - 10) + 8] = 15
    H_pair = np.repeat(np.eye(3)[None], T, axis=0)
    H_pair[1:, 0, 2] = -1.0
    return F, H_pair


def test_backgrounds_on_a_lazy_clip_equal_the_in_memory_ones(tmp_path, monkeypatch):
    from keypose_flow.refine.background import homography_mosaic, static_backgrounds
    F, H_pair = _moving_clip()
    la = _spooled(tmp_path, F, chunk_len=4)
    ref = homography_mosaic(F, H_pair, k=3, step=2)
    out = ArraySpool(tmp_path / "out.h5", F.shape, np.uint8, chunk_len=3)
    got = homography_mosaic(la, H_pair, k=3, step=2, out=out)
    assert digest_array(got.finish()) == digest_array(ref)
    ref_s = static_backgrounds(F, max_frames=9)
    got_s = static_backgrounds(la, max_frames=9)
    assert digest_array(got_s) == digest_array(ref_s)


def _stream_pipeline(tmp_path, frames=24):
    import yaml
    doc = {"name": "stream", "stages": {
        "scene": {"uses": "source/synthetic",
                  "params": {"activity": "walking", "driver": "model", "n_frames": frames, "width": 96,
                             "height": 72, "person_px": 40.0, "camera": "pan", "seed": 2,
                             "n_distractors": 0}},
        "registration": {"uses": "registration/static", "inputs": {"scene": "scene"}},
        "background": {"uses": "background/static_median", "inputs": {"scene": "scene"},
                       "params": {"max_frames": 9}},
        "mosaic": {"uses": "background/homography_mosaic",
                   "inputs": {"scene": "scene", "registration": "registration"}, "params": {"k": 2}},
    }}
    p = tmp_path / "stream.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_a_pipeline_streams_long_arrays_with_the_same_digests(tmp_path, monkeypatch):
    """The synthetic source writing its frames, backgrounds and masks through spools, the background
    stages reading them lazily and writing theirs in chunks: every stage digest equals the in-memory
    run's, and the consumers really got lazy arrays."""
    from keypose_flow.engine.runner import run_pipeline
    p = _stream_pipeline(tmp_path)
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "1000")
    mem = run_pipeline(str(p), cache_dir=tmp_path / "mem")
    assert mem.ok, mem.records[mem.failed].traceback if mem.failed else ""
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "0.05")
    lazy = run_pipeline(str(p), cache_dir=tmp_path / "lazy")
    assert lazy.ok, lazy.records[lazy.failed].traceback if lazy.failed else ""
    assert {s: r.digests for s, r in lazy.records.items()} == {s: r.digests for s, r in mem.records.items()}
    scene = lazy.artefact("scene")
    assert isinstance(scene["frames"], LazyArray) and isinstance(scene["groundtruth"]["person_mask"], LazyArray)
    assert isinstance(lazy.artefact("background")["frames"], LazyArray)
    assert not list((tmp_path / "lazy" / "tmp").glob("scratch-*"))   # spools removed once stored
