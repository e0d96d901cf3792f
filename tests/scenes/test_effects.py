"""Image effects: severity 0 is the identity, larger severities degrade more, all deterministic."""
import numpy as np
import pytest

from keypose_flow.scenes.effects import Effects, add_noise, apply_effects, blur, jpeg


@pytest.fixture()
def img():
    rng = np.random.default_rng(0)
    x = np.linspace(0, 255, 160)
    base = np.tile(x, (120, 1))[..., None].repeat(3, axis=2)
    return np.clip(base + rng.normal(0, 20, base.shape), 0, 255).astype(np.uint8)


def test_zero_severity_is_identity(img):
    out = apply_effects(img, Effects(0, 0, 0), np.random.default_rng(0))
    np.testing.assert_array_equal(out, img)


def test_noise_grows_with_severity_and_is_seeded(img):
    d = [np.std(add_noise(img, s, np.random.default_rng(1)).astype(float) - img) for s in (0.2, 0.5, 1.0)]
    assert d[0] < d[1] < d[2]
    assert 8 < d[2] < 16          # read noise 8 + shot noise ~0.6 sqrt(I)
    np.testing.assert_array_equal(add_noise(img, 0.5, np.random.default_rng(3)),
                                  add_noise(img, 0.5, np.random.default_rng(3)))


def test_blur_and_jpeg_reduce_detail(img):
    def hf(x):
        return np.abs(np.diff(x.astype(float), axis=1)).mean()
    assert hf(blur(img, 1.0)) < hf(blur(img, 0.3)) < hf(img)
    assert np.abs(jpeg(img, 1.0).astype(float) - img).mean() > np.abs(jpeg(img, 0.2).astype(float) - img).mean()


def test_severity_out_of_range_is_refused():
    with pytest.raises(ValueError, match="noise"):
        Effects(noise=1.5)
