import numpy as np
import pytest

from keypose_flow.refine.appearance import histogram_from_pixels, part_histograms, quantise
from keypose_flow.refine.likelihood import (PixelLikelihood, background_log_density,
                                            histogram_log_density)


def scene(rng):
    """One frame: textured background, two 'parts' (red box, blue box), and its true label map."""
    bg = rng.integers(60, 200, (60, 80, 3)).astype(np.uint8)
    img = bg.copy()
    lab = np.zeros((60, 80), np.uint8)
    img[10:30, 20:30] = (30, 30, 220); lab[10:30, 20:30] = 1
    img[30:50, 20:30] = (220, 40, 30); lab[30:50, 20:30] = 2
    img = np.clip(img.astype(int) + rng.integers(-5, 6, img.shape), 0, 255).astype(np.uint8)
    return img, bg, lab


@pytest.mark.parametrize("space", ["hsv", "bgr"])
def test_quantise_range_and_histograms(space):
    rng = np.random.default_rng(0)
    img, bg, lab = scene(rng)
    q = quantise(img, 8, space)
    assert q.dtype == np.int32 and q.min() >= 0 and q.max() < 512
    hist, bh = part_histograms(q[None], lab[None], 3, 8, space)
    assert hist.shape == (3, 8, 8, 8) and bh.shape == (8, 8, 8)
    np.testing.assert_allclose(hist.reshape(3, -1).sum(1), 1.0)
    assert hist.min() > 0 and bh.min() > 0
    # part 0 (red box) puts its mass on the red bin
    red_bin = quantise(np.array([[[30, 30, 220]]], np.uint8), 8, space)[0, 0]
    assert hist[0].ravel()[red_bin] > 20 * hist[1].ravel()[red_bin]
    # part 2 covers no pixel: falls back to the body histogram
    np.testing.assert_allclose(hist[2], histogram_from_pixels(q[lab > 0], 8, space))


def test_histogram_floor():
    h = histogram_from_pixels(np.array([0, 0, 0]), 4, "bgr", smooth=0, floor=0.1)
    assert h.min() == pytest.approx(0.1 / 64) and h.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="floor"):
        histogram_from_pixels(np.array([0]), 4, floor=0.0)


@pytest.mark.parametrize("with_background", [True, False])
def test_true_labels_score_best(with_background):
    rng = np.random.default_rng(1)
    img, bg, lab = scene(rng)
    q = quantise(img, 8, "hsv")
    hist, bh = part_histograms(q[None], lab[None], 2, 8, "hsv")
    L = PixelLikelihood(img[None], hist, "hsv", backgrounds=bg[None] if with_background else None,
                        background_hist=bh)
    truth = L.log_likelihood(0, lab)
    shifted = L.log_likelihood(0, np.roll(lab, 6, axis=1))
    swapped = L.log_likelihood(0, np.where(lab > 0, 3 - lab, 0).astype(np.uint8))
    empty = L.log_likelihood(0, np.zeros_like(lab))
    assert truth > shifted and truth > swapped and truth > empty
    # the gain over a region of interest equals the full computation
    roi = lab[5:55, 15:40]
    assert L.gain(0, roi, offset=(15, 5)) == pytest.approx(truth - empty, rel=1e-5)


def test_stride_keeps_scale():
    rng = np.random.default_rng(2)
    img, bg, lab = scene(rng)
    q = quantise(img, 8, "hsv")
    hist, bh = part_histograms(q[None], lab[None], 2, 8, "hsv")
    L1 = PixelLikelihood(img[None], hist, "hsv", backgrounds=bg[None])
    L2 = PixelLikelihood(img[None], hist, "hsv", backgrounds=bg[None], stride=2)
    assert L2.shape == (30, 40)
    g1 = L1.gain(0, lab)
    g2 = L2.gain(0, np.ascontiguousarray(lab[::2, ::2]))
    assert g2 == pytest.approx(g1, rel=0.15)


def test_background_density_peaks_at_background():
    rng = np.random.default_rng(3)
    _, bg, _ = scene(rng)
    noisy = np.clip(bg.astype(int) + 80, 0, 255).astype(np.uint8)
    same = background_log_density(bg[None], bg[None], "bgr", sigma=10)
    off = background_log_density(noisy[None], bg[None], "bgr", sigma=10)
    assert (same > off).mean() > 0.95
    assert np.isfinite(off).all()       # the outlier floor bounds the cost
    d = histogram_log_density(np.full((4, 4, 4), 1 / 64), "bgr")
    np.testing.assert_allclose(d, -np.log(256.0 ** 3))


def test_estimate_sigma_tracks_noise():
    from keypose_flow.refine.likelihood import estimate_sigma
    rng = np.random.default_rng(4)
    bg = rng.integers(40, 200, (2, 40, 50, 3)).astype(np.uint8)
    noisy = np.clip(bg + rng.normal(0, 15, bg.shape), 0, 255).astype(np.uint8)
    s = estimate_sigma(noisy, bg, "bgr")
    assert 12 < s < 18
    assert estimate_sigma(bg, bg, "bgr") == 6.0          # clipped below
    img, b, lab = scene(rng)
    q = quantise(img, 8, "bgr")
    hist, _ = part_histograms(q[None], lab[None], 2, 8, "bgr")
    L = PixelLikelihood(img[None], hist, "bgr", backgrounds=b[None], sigma=0.0)
    assert 6.0 <= L.sigma <= 30.0


@pytest.mark.parametrize("with_background", [True, False])
def test_shared_frame_tables_equal_fresh_ones(with_background):
    """The per-frame tables shared through a FrameTables store are bit for bit the fresh ones, whatever
    window (frames seen before, new ones, in any order) asks; other settings are other entries."""
    from keypose_flow.refine.likelihood import FrameTables

    rng = np.random.default_rng(3)
    frames = rng.integers(0, 256, (7, 30, 41, 3)).astype(np.uint8)
    bgs = np.clip(frames.astype(int) + rng.integers(-20, 21, frames.shape), 0, 255).astype(np.uint8)
    hist = rng.random((3, 8, 8, 8)) + 0.01
    hist /= hist.sum(axis=(1, 2, 3), keepdims=True)
    bh = np.full((8, 8, 8), 1.0 / 512)
    store = FrameTables()

    def lik(sl, tables, **kw):
        return PixelLikelihood(frames[sl], hist, "hsv", backgrounds=bgs[sl] if with_background else None,
                               background_hist=bh, stride=2, tables=tables, **kw)

    for sl in (slice(0, 4), slice(2, 7), slice(0, 7), np.array([5, 1, 3])):
        a, b = lik(sl, None), lik(sl, store)
        assert a.q.dtype == b.q.dtype == np.int32 and a.log_out.dtype == b.log_out.dtype
        assert np.array_equal(a.q, b.q) and np.array_equal(a.log_out, b.log_out)
    assert store.misses == 7 and store.hits == 4 + 5 + 7 + 3 - 7
    if with_background:            # another sigma: other background tables, not the stored ones
        a, b = lik(slice(0, 3), None, sigma=5.0), lik(slice(0, 3), store, sigma=5.0)
        assert np.array_equal(a.log_out, b.log_out) and store.misses == 10
    # the store is bounded: least recently used entries go first
    one = store._d[next(iter(store._d))]
    size = one[0].nbytes + (0 if one[1] is None else one[1].nbytes)
    small = FrameTables(max_bytes=2 * size)
    lik(slice(0, 5), small)
    assert len(small) == 2 and small._bytes <= 2 * size
    assert np.array_equal(lik(slice(3, 5), small).q, lik(slice(3, 5), None).q) and small.hits == 2


def test_edge_maps_kept_by_content_equal_fresh_ones(monkeypatch):
    """EdgeMaps' per-frame distance tables come from its content-keyed store (EDGE_TABLES) when a frame
    was seen before: bit for bit the tables a fresh computation gives, with and without backgrounds."""
    import keypose_flow.refine.edges as edges
    from keypose_flow.refine.likelihood import FrameTables

    rng = np.random.default_rng(5)
    frames = np.zeros((5, 40, 52, 3), np.uint8)
    for t in range(5):
        frames[t, 8 + t:30, 10:25 + 2 * t] = rng.integers(80, 255, 3)
    frames = np.clip(frames.astype(int) + rng.integers(0, 30, frames.shape), 0, 255).astype(np.uint8)
    bgs = np.clip(frames.astype(int) // 3, 0, 255).astype(np.uint8)
    st = edges.EdgeSettings()
    monkeypatch.setattr(edges, "EDGE_TABLES", FrameTables(max_bytes=0))
    fresh = {b: edges.EdgeMaps(frames, 2, st, bgs if b else None).cost for b in (True, False)}
    store = FrameTables()
    monkeypatch.setattr(edges, "EDGE_TABLES", store)
    for sl in (slice(0, 3), slice(1, 5), np.array([4, 0, 2])):
        for b in (True, False):
            got = edges.EdgeMaps(frames[sl], 2, st, bgs[sl] if b else None).cost
            assert np.array_equal(got, fresh[b][sl])
    assert store.misses == 2 * 5 and store.hits == 2 * (3 + 4 + 3) - 2 * 5


def test_tables_of_more_frames_than_a_batch_equal_one_pass():
    from keypose_flow.refine.likelihood import TABLE_BATCH, FrameTables, PixelLikelihood
    rng = np.random.default_rng(5)
    n = TABLE_BATCH + 9
    frames = rng.integers(0, 256, (n, 12, 16, 3), dtype=np.uint8)
    bgs = rng.integers(0, 256, (n, 12, 16, 3), dtype=np.uint8)
    hist = rng.random((13, 8, 8, 8))
    hist /= hist.sum(axis=(1, 2, 3), keepdims=True)
    one = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, sigma=12.0, stride=2, tables=None)
    store = FrameTables()
    PixelLikelihood(frames[3:7], hist, "hsv", backgrounds=bgs[3:7], sigma=12.0, stride=2, tables=store)
    batched = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, sigma=12.0, stride=2, tables=store)
    assert len(store) == n
    np.testing.assert_array_equal(batched.q, one.q)
    np.testing.assert_array_equal(batched.log_out, one.log_out)


@pytest.mark.parametrize("space", ["hsv", "bgr"])
@pytest.mark.parametrize("bins", [2, 7, 16, 64])
def test_quantise_from_tables_equals_the_per_pixel_formula(space, bins, rng=np.random.default_rng(5)):
    from keypose_flow.refine.appearance import channel_ranges, convert_colour, quantise

    levels = np.arange(256, dtype=np.uint8)
    every = np.stack(np.broadcast_arrays(levels[:, None], levels[None, :], levels[::-1][:, None]), -1)
    images = np.concatenate([every[None], rng.integers(0, 256, (3, 256, 256, 3), dtype=np.uint8)])
    conv = convert_colour(images, space).astype(np.int32)
    idx = np.minimum((conv * bins) // channel_ranges(space).astype(np.int32), bins - 1)
    ref = (idx[..., 0] * bins + idx[..., 1]) * bins + idx[..., 2]
    got = quantise(images, bins, space)
    assert got.dtype == np.int32 and got.shape == images.shape[:-1] and np.array_equal(got, ref)
