"""Issue 18 (long clips in bounded memory): the whole-clip holders of the walking pipeline — the person
masks, the person-free background, the appearance histograms — computed a chunk of frames at a time and
into spools give the values of the one-shot computation, bit for bit, from in-memory or lazy inputs."""
from __future__ import annotations

import numpy as np
import pytest

import keypose_flow.placement.background as pfb
import keypose_flow.refine.appearance as appearance
import keypose_flow.refine.labels as labels
from keypose_flow.body import standard_body
from keypose_flow.engine.arrays import ArraySpool, LazyArray
from keypose_flow.placement.background import CleanBackgroundSettings, person_free_background
from keypose_flow.refine.appearance import AppearanceSettings, learn_appearance, part_histograms, quantise
from keypose_flow.refine.labels import label_frames, person_masks
from tests.placement.test_background import _ground_h, toward_scene

ONE_CHUNK = 10 ** 9


@pytest.fixture(scope="module")
def scene():
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward_scene(n=44)
    valid = np.ones(len(frames), bool)
    valid[[3, 17, 18, 40]] = False          # frames without a pose: masked nowhere, not learned from
    return J1, valid, cams, frames, medians


class Spools:
    """``allocate(shape, dtype)`` giving small-chunked ArraySpools in one scratch file, as Context.allocate
    does above $KEYPOSE_FLOW_LAZY_MB."""

    def __init__(self, folder):
        import h5py
        self.path = str(folder / "spools.h5")
        self.file = h5py.File(self.path, "w")
        self.made = []

    def __call__(self, shape, dtype, fill=0):
        sp = ArraySpool(self.path, shape, dtype, fill, chunk_len=5, file=self.file,
                        name=f"s{len(self.made)}")
        self.made.append(sp)
        return sp


def _lazy(tmp_path, name, a):
    import h5py
    p = tmp_path / f"{name}.h5"
    with h5py.File(p, "w") as f:
        f.create_dataset("x", data=a, chunks=(3,) + a.shape[1:])
    return LazyArray(str(p), "x")


def test_person_masks_in_chunks_and_into_a_spool_are_the_one_shot_masks(scene, tmp_path, monkeypatch):
    J1, valid, cams, frames, _ = scene
    n, H, W = frames.shape[:3]
    body = standard_body(1.0)
    # the one-shot computation (every valid frame labelled and dilated at once)
    lab = label_frames(J1[valid], body, [c for c, v in zip(cams, valid) if v], (H, W), 1.5) > 0
    k = np.ones((13, 13), np.uint8)
    import cv2
    want = np.zeros((n, H, W), bool)
    want[valid] = np.stack([cv2.dilate(m.astype(np.uint8), k) > 0 for m in lab])
    assert want.any() and not want[3].any()
    monkeypatch.setattr(labels, "MASK_CHUNK", 7)       # chunks cross the invalid frames 17, 18
    got = person_masks(J1, valid, body, cams, (H, W), 1.5, 6)
    assert got.dtype == bool and np.array_equal(got, want)
    spools = Spools(tmp_path)
    sp = person_masks(J1, valid, body, cams, (H, W), 1.5, 6, allocate=spools)
    assert sp is spools.made[0] and np.array_equal(sp[0:n], want)
    assert np.array_equal(np.asarray(sp.finish()), want) and np.array_equal(sp[n - 2:n], want[n - 2:])


@pytest.mark.parametrize("pan", [0.0, 1.0])
def test_the_person_free_background_from_lazy_inputs_into_spools_is_the_in_memory_one(scene, tmp_path,
                                                                                      monkeypatch, pan):
    J1, valid, cams, frames, medians = scene
    n, H, W = frames.shape[:3]
    Hg = _ground_h(cams)
    if pan:     # the ground homographies differ per frame: candidates warp differently
        Hg = np.stack([np.array([[1.0, 0, 40 * pan * k], [0, 1.0, 0], [0, 0, 1]]) for k in range(n)]) @ Hg
    masks = person_masks(J1, valid, standard_body(1.0), cams, (H, W))
    settings = CleanBackgroundSettings(clean_candidates=16)
    monkeypatch.setattr(pfb, "_BLOCK", ONE_CHUNK)
    want_out, want_tr = person_free_background(frames, medians, Hg, masks, valid, settings)
    assert (~want_tr).any() and not np.array_equal(want_out, medians)    # something was rebuilt
    monkeypatch.setattr(pfb, "_BLOCK", 6)
    out, tr = person_free_background(frames, medians, Hg, masks, valid, settings)
    assert np.array_equal(out, want_out) and np.array_equal(tr, want_tr)
    spools = Spools(tmp_path)
    lazy_masks = spools((n, H, W), bool)          # an unfinished spool, as person_masks(allocate=) leaves it
    for s in range(0, n, 4):
        lazy_masks[s:s + 4] = masks[s:s + 4]
    out, tr = person_free_background(_lazy(tmp_path, "frames", frames), _lazy(tmp_path, "bg", medians), Hg,
                                     lazy_masks, valid, settings, allocate=spools)
    assert isinstance(out, ArraySpool) and isinstance(tr, ArraySpool)
    assert np.array_equal(np.asarray(out.finish()), want_out) and np.array_equal(np.asarray(tr.finish()), want_tr)


def test_person_free_background_names_a_backgrounds_shape_that_is_not_the_frames(scene):
    J1, valid, cams, frames, medians = scene
    masks = np.zeros(frames.shape[:3], bool)
    with pytest.raises(ValueError, match="backgrounds must be"):
        person_free_background(frames, medians[:-1], _ground_h(cams), masks)


def test_appearance_learned_in_chunks_from_a_lazy_clip_is_the_one_shot_one(scene, tmp_path, monkeypatch):
    J1, valid, cams, frames, _ = scene
    n, H, W = frames.shape[:3]
    body = standard_body(1.0)
    s = AppearanceSettings()
    det = np.array([0, 5, 9, 16, 19, 25, 30, 31, 43])
    # the one-shot computation from the module's own pieces: every frame around a detection at once
    use = np.unique(np.clip((det[:, None] + np.arange(-1, 2)).ravel(), 0, n - 1))
    use = use[valid[use]]
    lab = label_frames(J1[use], body, [cams[i] for i in use], (H, W), s.shrink)
    near = label_frames(J1[use], body, [cams[i] for i in use], (H, W), 1.0 / s.shrink) > 0
    lab[(lab == 0) & near] = 255
    want_h, want_bg = part_histograms(quantise(frames[use], s.bins, s.space), lab, body.n_parts, s.bins,
                                      s.space, s.smooth, s.floor)

    def cams_of(u):
        return [cams[i] for i in u]
    monkeypatch.setattr(appearance, "APPEARANCE_CHUNK", 4)
    for fr in (frames, _lazy(tmp_path, "frames", frames)):
        got = learn_appearance(fr, J1, valid, cams_of, det, body, s)
        assert np.array_equal(got["frames"], use)
        assert np.array_equal(got["hist"], want_h) and np.array_equal(got["background_hist"], want_bg)


def test_the_person_free_background_stage_writes_spools_with_the_in_memory_values(tmp_path, monkeypatch):
    """``placement/person_free_background`` run with every image stack spooled ($KEYPOSE_FLOW_LAZY_MB = 0:
    lazy scene frames and backgrounds in, spools out) gives the arrays of the run held in memory, and those
    are the function's on the stage's masks."""
    from keypose_flow.artefacts import Scene
    from keypose_flow.engine.stage import Context
    from keypose_flow.refine.poses import poses_artefact
    from keypose_flow_plugins.placement.person_free import Params, PersonFreeBackground
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward_scene(n=30)
    n, H, W = frames.shape[:3]
    valid = np.ones(n, bool)
    valid[[4, 5]] = False
    scene = Scene.of_frames(frames).to_artefact()
    scene["K"] = cams[0].K
    Hg = _ground_h(cams)
    reg = {"H_ground": Hg, "H_pair": np.repeat(np.eye(3)[None], n, 0), "inliers": np.zeros(n, int),
           "valid": np.ones(n, bool), "static": True}
    poses = poses_artefact(model, phase, alpha, xy, heading, valid)
    params = Params(clean_candidates=12)

    def run(lazy: bool):
        ctx = Context("clean", scratch_dir=str(tmp_path / ("lazy" if lazy else "mem")))
        sc = dict(scene, frames=_lazy(tmp_path, "frames", frames)) if lazy else scene
        back = {"frames": _lazy(tmp_path, "bg", medians) if lazy else medians, "enabled": True}
        return PersonFreeBackground().run({"scene": sc, "registration": reg, "poses": poses, "background": back},
                                          params, ctx)["background"]

    mem = run(False)
    assert isinstance(mem["frames"], np.ndarray) and isinstance(mem["trusted"], np.ndarray)
    monkeypatch.setenv("KEYPOSE_FLOW_LAZY_MB", "0")
    lazy = run(True)
    assert isinstance(lazy["frames"], ArraySpool) and isinstance(lazy["trusted"], ArraySpool)
    assert np.array_equal(np.asarray(lazy["frames"].finish()), mem["frames"])
    assert np.array_equal(np.asarray(lazy["trusted"].finish()), mem["trusted"])
    masks = person_masks(poses["joints"], valid, standard_body(1.0), cams, (H, W), params.mask_scale,
                         params.mask_margin)
    want, want_tr = person_free_background(frames, medians, Hg, masks, valid, params)
    assert np.array_equal(mem["frames"], want) and np.array_equal(mem["trusted"], want_tr)
    assert not np.array_equal(want, medians)          # something was rebuilt


def test_a_spool_file_mostly_of_intermediate_spools_is_copied_not_adopted(tmp_path):
    """A stage's scratch file becomes the cache entry (no copy) unless most of it is spools the artefact
    does not use (HDF5 keeps a deleted dataset's bytes: the entry would carry a dead copy of the clip)."""
    from keypose_flow.engine import h5store
    from keypose_flow.engine.hashing import digest_artefact, normalize_artefact
    spools = Spools(tmp_path)
    frames = np.random.default_rng(2).integers(0, 256, (40, 30, 40, 3), dtype=np.uint8)
    raw, small = spools(frames.shape, np.uint8), spools((40, 15, 20, 3), np.uint8)
    for t in range(40):
        raw[t] = frames[t]
        small[t] = frames[t, ::2, ::2]
    out = small.finish()
    raw.finish()
    spools.file.close()
    art = normalize_artefact({"frames": out, "n": 40})
    assert not h5store.can_adopt(art, spools.path)            # 4/5 of the file is the unused raw clip
    want = digest_artefact(art)
    h5store.write_artefact(str(tmp_path / "entry.h5"), art, {"plugin": "x"}, adopt=spools.path)
    back = h5store.read_artefact(str(tmp_path / "entry.h5"))
    assert digest_artefact(normalize_artefact(back)) == want
    assert (tmp_path / "entry.h5").stat().st_size < 0.5 * frames.nbytes
    only = Spools(tmp_path / "x") if (tmp_path / "x").mkdir() is None else None
    sp = only((40, 15, 20, 3), np.uint8)
    for t in range(40):
        sp[t] = frames[t, ::2, ::2]
    la = sp.finish()
    only.file.close()
    assert h5store.can_adopt(normalize_artefact({"frames": la}), only.path)     # nothing unused: adopted
