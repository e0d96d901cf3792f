"""OpenCV's RANSAC in the persons code draws from the per-thread ``cv::theRNG()``, whose state is whatever ran
before in the thread (stage order, parallel stages): it is seeded where it is used."""
import cv2
import numpy as np

H, W = 240, 320


def test_pair_homographies_seeds_opencvs_rng():
    """RANSAC in `pair_homographies` draws from OpenCV's per-thread RNG: it is seeded first, so the result and
    the RNG's state after it do not depend on what ran before in the thread."""
    from keypose_flow.persons.tracks import pair_homographies

    rng = np.random.default_rng(0)
    bg = cv2.GaussianBlur(rng.integers(0, 255, (H + 40, W + 40, 3), dtype=np.uint8), (5, 5), 0)
    frames = np.stack([bg[20:20 + H, 20 + 2 * t:20 + 2 * t + W] for t in range(4)])   # a pan, 2 px a frame

    def after(state_seed):
        cv2.setRNGSeed(state_seed)
        cv2.randu(np.zeros(7, np.float32), 0, 1)                     # some earlier use of the RNG
        Hs = pair_homographies(frames)
        probe = np.zeros(5, np.float32)
        cv2.randu(probe, 0, 1)
        return Hs, probe

    (H1, p1), (H2, p2) = after(1), after(987)
    np.testing.assert_array_equal(H1, H2)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_allclose(H1[1:, 0, 2], -2.0, atol=0.1)         # the background moves 2 px left
