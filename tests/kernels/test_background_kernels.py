"""The background builder's kernels against plain numpy references."""
import numpy as np
import pytest

from keypose_flow.refine.background import _merge_exchange_pairs, masked_median, match_gain


def reference_masked_median(stack, valid):
    x = stack.astype(np.float32)
    x[~valid] = np.inf
    x.sort(axis=0)
    count = valid.sum(axis=0)
    idx = np.maximum(count - 1, 0) // 2
    med = np.take_along_axis(x, idx[None, :, :, None].repeat(x.shape[-1], axis=-1), axis=0)[0]
    med[count == 0] = np.nan
    return med, count


@pytest.mark.parametrize("n", list(range(1, 18)))
def test_sorting_network_sorts(n):
    rng = np.random.default_rng(n)
    x = rng.integers(0, 4, size=(n, 500))
    planes = [row.copy() for row in x]
    for i, j in _merge_exchange_pairs(n):
        lo, hi = np.minimum(planes[i], planes[j]), np.maximum(planes[i], planes[j])
        planes[i], planes[j] = lo, hi
    np.testing.assert_array_equal(np.stack(planes), np.sort(x, axis=0))


@pytest.mark.parametrize("n", [1, 2, 5, 12, 13])
def test_masked_median_equals_sorting(n):
    rng = np.random.default_rng(n)
    stack = rng.integers(0, 256, size=(n, 20, 30, 3), dtype=np.uint8)
    stack[:, :4] = rng.integers(250, 256, size=(n, 4, 30, 3))        # ties with the 255 sentinel
    valid = rng.random((n, 20, 30)) > 0.3
    valid[:, 10:] = True
    med, count = masked_median(stack, valid)
    ref, rcount = reference_masked_median(stack, valid)
    np.testing.assert_array_equal(count, rcount)
    np.testing.assert_array_equal(med, ref)                           # NaN where nothing is valid
    assert np.isnan(med[count == 0]).all()
    # other dtypes take the np.sort path
    medf, _ = masked_median(stack.astype(np.float64), valid)
    np.testing.assert_array_equal(medf, ref)


def test_match_gain_recovers_a_channel_gain():
    rng = np.random.default_rng(0)
    bg = rng.integers(40, 200, size=(60, 80, 3), dtype=np.uint8)
    gain = np.array([1.2, 0.9, 1.05])
    frame = np.clip(np.round(bg * gain), 0, 255).astype(np.uint8)
    out = match_gain(bg, frame)
    assert np.abs(out.astype(int) - frame.astype(int)).max() <= 2
    # too few usable pixels: the background unchanged
    np.testing.assert_array_equal(match_gain(bg, frame, valid=np.zeros((60, 80), bool)), bg)
