"""A background without the person, for measuring her silhouette (:mod:`keypose_flow.placement.contact`).

The background builders (``background/*``) take the median of a frame's neighbours. A walker seen
front-on or from behind (coming towards the camera or going away) stays at nearly the same pixels for
seconds, so that median holds her body: the foreground left is her outline and the textured parts of
her clothes, and the lowest foreground pixel under her feet is several pixels above where her feet
touch the ground (measured on the stress world's static front/back views: 6–10 px, 20–110 cm of depth).

Here each frame's background around the person is rebuilt from frames where she stands elsewhere:
every candidate frame ``j`` (the clip at a stride) is warped into frame ``t`` by the ground plane's
homography ``H_t H_j⁻¹`` (exact for the ground around the feet, the part the depth comes from), the
person's pixels of frame ``j`` (the initial poses' body, enlarged) are left out, and per pixel the
median of the ``n_samples`` samples nearest in time that remain is taken (near frames: the least
parallax and exposure change). Pixels with fewer than ``clean_min_samples`` such samples keep the given
background, and so do those where the given one is within ``clean_keep`` of the rebuilt one (there it
did not hold the person: a walker seen from the side, whom the median already left out).
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param
from ..refine.background import masked_median

__all__ = ["CleanBackgroundSettings", "person_regions", "person_free_background"]

#: candidates warped between the checks whether every pixel has its samples
_CHUNK = 4


@dataclass
class CleanBackgroundSettings:
    """Settings of :func:`person_free_background`."""

    clean_background: bool = param(True, "rebuild the background around the person from frames where she "
                                   "stands elsewhere (the background model's median holds a walker seen "
                                   "front-on or from behind)")
    clean_candidates: int = param(48, "at most this many frames of the clip (at a regular stride) are "
                                  "candidate background samples of each frame", low=2)
    clean_samples: int = param(5, "per pixel, the median of this many person-free samples nearest in time",
                               low=1)
    clean_min_samples: int = param(3, "fewer person-free samples: the pixel keeps the given background",
                                   low=1)
    clean_keep: float = param(20.0, "a pixel of the given background that differs from the rebuilt one by at "
                              "most this (largest channel, grey levels) is kept (it did not hold the person)",
                              low=0)
    clean_pad: float = param(0.35, "the rebuilt region: the person's box widened by this fraction of its "
                             "height on every side", low=0)


#: frames of the backgrounds, masks and outputs read and written at a time (bounded memory on a long clip)
_BLOCK = 64


def _rows(a, s: int, e: int, dtype=None) -> np.ndarray:
    """Rows ``s:e`` of an ndarray or a lazy array (LazyArray, ArraySpool) as an ndarray."""
    return np.asarray(a[s:e], dtype)


def person_regions(masks: np.ndarray, pad: float) -> np.ndarray:
    """Boxes (T, 4) int ``x0, y0, x1, y1`` (exclusive ends) around each frame's person mask, widened by
    ``pad`` × the box height; ``-1`` rows where the mask is empty.

    ``masks`` (T, H, W) bool may be lazy (read :data:`_BLOCK` frames at a time)."""
    T, H, W = masks.shape
    out = np.full((T, 4), -1, int)
    for s in range(0, T, _BLOCK):
        blk = _rows(masks, s, min(s + _BLOCK, T), bool)
        for i, m in enumerate(blk):
            ys, xs = np.nonzero(m)
            if not len(ys):
                continue
            mg = int(np.ceil(pad * (ys.max() - ys.min() + 1)))
            out[s + i] = (max(xs.min() - mg, 0), max(ys.min() - mg, 0), min(xs.max() + mg + 1, W),
                          min(ys.max() + mg + 1, H))
    return out


def person_free_background(frames: np.ndarray, backgrounds: np.ndarray, H_ground: np.ndarray,
                           masks: np.ndarray, frames_to_clean: np.ndarray | None = None,
                           settings: CleanBackgroundSettings = CleanBackgroundSettings(),
                           allocate=None) -> tuple[np.ndarray, np.ndarray]:
    """Backgrounds (T, H, W, 3) uint8 whose region around the person is rebuilt without her (module doc).

    Only the candidate frames (at most ``clean_candidates``) are held in memory; the backgrounds, masks
    and outputs are read and written :data:`_BLOCK` frames at a time, in order, so every array may be
    lazy (an HDF5 ``LazyArray``, an ``ArraySpool``).

    Parameters
    ----------
    frames, backgrounds : array of shape (T, H, W, 3), uint8 BGR
        The video and the background model's frames (kept outside the rebuilt regions).
    H_ground : ndarray of shape (T, 3, 3)
        Ground plane (metres, z = 0) → pixels of each frame.
    masks : array of shape (T, H, W) bool
        Where the person may be in each frame (:func:`keypose_flow.refine.labels.person_masks`); an
        empty mask (no pose known) leaves that frame's samples all usable and its region not rebuilt.
    frames_to_clean : ndarray of shape (T,) bool, optional
        Frames whose region is rebuilt (default: every frame with a non-empty mask).
    settings : CleanBackgroundSettings
    allocate : callable, optional
        ``allocate(shape, dtype)`` returning an array to fill in order along axis 0 (a stage's
        :meth:`keypose_flow.engine.stage.Context.allocate`: a long clip's outputs go to its scratch
        file). Default: ndarrays.

    Returns
    -------
    backgrounds : array of shape (T, H, W, 3), uint8
        A copy of ``backgrounds`` with each rebuilt region replaced.
    trusted : array of shape (T, H, W), bool
        False inside a rebuilt region where too few person-free samples were found (those pixels keep
        the given background, which may hold the person); True elsewhere.
    """
    frames, backgrounds, masks = (a if hasattr(a, "shape") else np.asarray(a) for a in (frames, backgrounds, masks))
    T, H, W = frames.shape[:3]
    if tuple(masks.shape) != (T, H, W):
        raise ValueError(f"person_free_background: masks must be (T, H, W) = {(T, H, W)} like the frames, "
                         f"got {tuple(masks.shape)}")
    if tuple(backgrounds.shape[:3]) != (T, H, W):
        raise ValueError(f"person_free_background: backgrounds must be (T, H, W, 3) = {(T, H, W, 3)} like "
                         f"the frames, got {tuple(backgrounds.shape)}")
    alloc = allocate if allocate is not None else (lambda shape, dtype: np.empty(shape, dtype))
    out = alloc((T, H, W, 3), np.uint8)
    trusted = alloc((T, H, W), bool)
    Hg = np.asarray(H_ground, float)
    ok_h = np.array([np.isfinite(h).all() and abs(np.linalg.det(h)) > 1e-12 for h in Hg])
    Hinv = np.stack([np.linalg.inv(h) if ok else np.eye(3) for h, ok in zip(Hg, ok_h)])
    boxes = person_regions(masks, settings.clean_pad)
    todo = (boxes[:, 0] >= 0) & ok_h
    if frames_to_clean is not None:
        todo &= np.asarray(frames_to_clean, bool)
    stride = max(1, int(np.ceil(T / settings.clean_candidates)))
    pool = np.arange(0, T, stride)
    # the only frames warped: the candidates (at most clean_candidates of them), held once
    need = pool[ok_h[pool]] if todo.any() else pool[:0]
    pool_frames = {int(j): np.asarray(frames[int(j)]) for j in need}
    pool_masks8 = {int(j): np.ascontiguousarray(np.asarray(masks[int(j)], bool)).view(np.uint8) for j in need}
    for s in range(0, T, _BLOCK):
        e = min(s + _BLOCK, T)
        out_b = np.array(_rows(backgrounds, s, e), np.uint8, copy=True)
        tr_b = np.ones((e - s, H, W), bool)
        rows = np.flatnonzero(todo[s:e])
        masks_b = _rows(masks, s, e, bool) if len(rows) else None
        for i in rows:
            _rebuild(int(s + i), out_b[i], tr_b[i], masks_b[i], frames, boxes, pool, ok_h, Hg, Hinv,
                     pool_frames, pool_masks8, settings)
        out[s:e] = out_b
        trusted[s:e] = tr_b
    return out, trusted


def _rebuild(t: int, out_t: np.ndarray, trusted_t: np.ndarray, mask_t: np.ndarray, frames, boxes, pool, ok_h,
             Hg, Hinv, pool_frames: dict, pool_masks8: dict, settings: CleanBackgroundSettings) -> None:
    """Rebuild frame ``t``'s region in place: ``out_t`` (H, W, 3) uint8 and ``trusted_t`` (H, W) bool."""
    x0, y0, x1, y1 = boxes[t]
    w, h = x1 - x0, y1 - y0
    cand = pool[(pool != t) & ok_h[pool]]
    cand = cand[np.argsort(np.abs(cand - t), kind="stable")]
    if len(cand) < settings.clean_min_samples:
        trusted_t[y0:y1, x0:x1] = False
        return
    # frame j's pixels -> frame t's crop: translate(-x0, -y0) H_t H_j^-1
    S = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1]])
    own = ~mask_t[y0:y1, x0:x1]
    k = settings.clean_samples
    # per pixel the first clean_samples free samples in candidate order (cand is sorted by |j - t|),
    # gathered into a short stack (the median of those, not a sort of every candidate); candidates
    # are warped a chunk at a time until every pixel has its clean_samples (the rest could not
    # change them: the output is that of warping every candidate)
    short = np.zeros((k, h, w, 3), np.uint8)
    taken = np.zeros((h, w), np.int64)
    for c0 in range(0, len(cand), _CHUNK):
        for j in cand[c0:c0 + _CHUNK]:
            M = S @ Hg[t] @ Hinv[j]
            # her pixels in frame j, and whatever frame j does not see (the border), are not free
            free = cv2.warpPerspective(pool_masks8[int(j)], M, (w, h), flags=cv2.INTER_NEAREST,
                                       borderMode=cv2.BORDER_CONSTANT, borderValue=1) == 0
            free &= taken < k
            if not free.any():
                continue
            img = cv2.warpPerspective(pool_frames[int(j)], M, (w, h), flags=cv2.INTER_LINEAR,
                                      borderMode=cv2.BORDER_CONSTANT)
            ys, xs = np.nonzero(free)
            short[taken[ys, xs], ys, xs] = img[ys, xs]
            taken[ys, xs] += 1
        if (taken >= k).all():
            break
    have = np.arange(k)[:, None, None] < taken[None]
    med, count = masked_median(short, have)
    good = count >= settings.clean_min_samples
    trusted_t[y0:y1, x0:x1] = good
    if not good.any():
        return
    # the frame's own exposure: per channel, the median ratio frame / rebuilt over pixels free in both
    both = good & own
    region = out_t[y0:y1, x0:x1].astype(np.float32)
    new = np.where(good[..., None], med, region)
    if both.sum() >= 20:
        f = np.asarray(frames[t])[y0:y1, x0:x1].astype(np.float32)
        gain = np.median((f[both] + 1.0) / (new[both] + 1.0), axis=0)
        new = np.where(good[..., None], new * np.clip(gain, 0.8, 1.25), new)
    rebuilt = np.clip(np.rint(new), 0, 255)
    keep = np.abs(rebuilt - region).max(axis=2) <= settings.clean_keep
    out_t[y0:y1, x0:x1] = np.where(keep[..., None], region, rebuilt).astype(np.uint8)
