"""The histograms' Gaussian smoothing written out (refine/appearance.gaussian_smooth) is scipy's, bit for bit."""
import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from keypose_flow.refine.appearance import gaussian_smooth, histogram_from_pixels


@pytest.mark.parametrize("wrap", [True, False])
def test_gaussian_smooth_is_scipys_gaussian_filter(wrap):
    rng = np.random.default_rng(0)
    mode = ["wrap" if wrap else "nearest", "nearest", "nearest"]
    for it in range(60):
        b = int(rng.integers(2, 12))                 # axes shorter than the kernel's radius too
        h = rng.poisson(rng.random() * 50, (b, b, b)).astype(float) if it % 2 else rng.random((b, b, b))
        for sigma in (0.7, 0.3, 1.3, 2.0):
            assert np.array_equal(gaussian_smooth(h, sigma, wrap), gaussian_filter(h, sigma=sigma, mode=mode))


def test_histograms_do_not_import_scipy():
    import subprocess
    import sys
    code = ("import numpy as np, sys; from keypose_flow.refine.appearance import histogram_from_pixels; "
            "histogram_from_pixels(np.arange(100) % 512, 8, 'hsv'); print(any(m.startswith('scipy') for m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
    h = histogram_from_pixels(np.arange(100) % 512, 8, "hsv")
    assert h.shape == (8, 8, 8) and h.sum() == pytest.approx(1.0)
