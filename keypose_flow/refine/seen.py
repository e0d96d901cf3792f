"""Was the background behind the person ever seen? (where image support can judge a pose at all)

The refiners' image support (:mod:`.visibility`) compares the frame with a synthesised background:
the per-pixel median of a static camera's frames, or for a moving camera the median of the frame and
its neighbours warped into it (:func:`keypose_flow.refine.background.homography_mosaic`: ``k``
neighbours ``step`` frames apart on each side). Where the person covers a pixel in at least half of
the frames that median is taken over, the median shows *her* — a ghost — and a pose sitting exactly
on her stands out from that "background" no more than a pose on empty ground does.

That happens with any footage whenever the background behind her is never uncovered: a camera that
follows her (she stays at one place in the image while the ground moves), a walk along the line of
sight (she covers the same rays for seconds), the first and last frames of a clip (the neighbours are
on one side only). On the stress world's rendered scenes the refiners reported ``weak_image_support``
on 20 of 48 walking scenes, on good fits in 13 (the body 1-5 % of her height off in the named
frames): docs/notes/2026-12-18d-video.md.

:func:`background_seen` marks, per frame, the body pixels whose background was seen (covered by her
in fewer than half of the median's samples), from the poses' own body masks and the cameras; the
support is then measured on those pixels only, and a frame with too few of them is not judged.
"""
from __future__ import annotations

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["background_seen", "background_seen_chunks", "is_static", "SEEN_RADIUS"]


def is_static(cameras) -> bool:
    """All cameras have the same ground homography (a static camera: one median background)."""
    if len(cameras) < 2:
        return True
    H0 = cameras[0].ground_homography()
    H0 = H0 / H0[2, 2]
    for c in cameras[1:]:
        H = c.ground_homography()
        if not np.allclose(H / H[2, 2], H0, rtol=1e-7, atol=1e-9 * np.abs(H0).max()):
            return False
    return True


def background_seen(occupied: np.ndarray, cameras, frames: np.ndarray | None = None, *, static: bool | None = None,
                    k: int = 6, step: int = 3, min_fraction: float = 0.5) -> np.ndarray:
    """Pixels whose synthesised background shows the scene, not the person.

    Parameters
    ----------
    occupied : ndarray of shape (T, H, W) bool
        Where the person is in every frame (the body of the poses; empty where no pose is known).
    cameras : list of Camera, length T
        Per-frame cameras; frame s's pixels on the ground map into frame t by ``H_t H_s^-1`` (the
        registration's ground homographies, which the mosaic warps with).
    frames : ndarray of shape (T',), optional
        Frame indices to return (default all ``T``).
    static : bool, optional
        A static camera (one median over the whole clip); default :func:`is_static` of the cameras.
    k, step : int
        The moving-camera background's neighbours (``MosaicSettings``: 6 on each side, 3 frames apart).
    min_fraction : float
        A pixel's background is not seen when she covers it in at least this fraction of the median's
        samples (0.5: the median is hers).

    Returns
    -------
    ndarray of shape (T', H, W) bool
        True where the background was seen.
    """
    occ = np.asarray(occupied, bool)
    if occ.ndim != 3:
        raise ValueError(f"background_seen: occupied must be (T, H, W) bool, got shape {occ.shape}")
    T, H, W = occ.shape
    if len(cameras) != T:
        raise ValueError(f"background_seen: {len(cameras)} cameras for {T} frames; pass one camera per frame")
    idx = np.arange(T) if frames is None else np.asarray(frames, int)
    if static is None:
        static = is_static(cameras)
    if static:
        frac = occ.mean(axis=0) if T else np.zeros((H, W))
        return np.broadcast_to(frac < min_fraction, (len(idx), H, W)).copy()
    Hg = [c.ground_homography() for c in cameras]
    m8 = occ.astype(np.uint8)
    ones = np.ones((H, W), np.uint8)
    out = np.ones((len(idx), H, W), bool)
    for n, t in enumerate(idx):
        cnt = m8[t].astype(np.int32)
        samples = np.ones((H, W), np.int32)      # a neighbour counts where it covers the pixel (as the mosaic)
        for j in range(-k, k + 1):
            s = t + j * step
            if j == 0 or not 0 <= s < T:
                continue
            with np.errstate(all="ignore"):
                M = Hg[t] @ np.linalg.inv(Hg[s])
            if not np.isfinite(M).all():
                continue
            cnt += cv2.warpPerspective(m8[s], M, (W, H), flags=cv2.INTER_NEAREST)
            samples += cv2.warpPerspective(ones, M, (W, H), flags=cv2.INTER_NEAREST)
        out[n] = cnt < min_fraction * samples
    return out


#: the body a little inside the refined one: her outline is uncertain by a few pixels, and a pixel at the
#: edge of the mask is not evidence that she covers it
SEEN_RADIUS = 0.8


def background_seen_chunks(joints: np.ndarray, valid: np.ndarray, body, cameras, shape: tuple[int, int],
                           chunk: int = 128, k: int | None = None, step: int | None = None):
    """:func:`background_seen` of a long clip without all its masks in memory at once.

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
        World joints of the poses, metres.
    valid : ndarray of shape (T,) bool
    body : BodyModel
    cameras : list of Camera, length T
    shape : (H, W)
    chunk : int
        Frames rendered at once (and the neighbours' margin around them).
    k, step : int, optional
        The moving background's neighbours (default :class:`keypose_flow.refine.background.MosaicSettings`).

    Returns
    -------
    callable ``(a, b) -> ndarray (b - a, H, W) bool``
        The seen pixels of frames ``a .. b - 1``.
    """
    from .background import MosaicSettings
    from .labels import person_masks

    k = MosaicSettings.k if k is None else int(k)
    step = MosaicSettings.step if step is None else int(step)
    valid = np.asarray(valid, bool)
    T = len(valid)
    H, W = shape
    static = is_static(cameras)

    def masks(a: int, b: int) -> np.ndarray:
        return person_masks(np.asarray(joints[a:b]), valid[a:b], body, cameras[a:b], (H, W),
                            radius_scale=SEEN_RADIUS, margin_px=0)

    if static:
        count = np.zeros((H, W), np.int32)
        for a in range(0, T, chunk):
            count += masks(a, min(T, a + chunk)).sum(axis=0, dtype=np.int32)
        seen_static = count < 0.5 * max(T, 1)
        return lambda a, b: np.broadcast_to(seen_static, (b - a, H, W))

    margin = k * step

    def seen(a: int, b: int) -> np.ndarray:
        lo, hi = max(0, a - margin), min(T, b + margin)
        return background_seen(masks(lo, hi), cameras[lo:hi], np.arange(a - lo, b - lo), static=False,
                               k=k, step=step)
    return seen
