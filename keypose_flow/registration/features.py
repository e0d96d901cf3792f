"""Interest points and descriptor matching: one small wrapper over the cv2 calls we use.

Detectors: ``"orb"`` (FAST + rotated BRIEF, Hamming), ``"sift"`` (DoG + SIFT, L2) and ``"akaze"``
(when the installed OpenCV ships it; OpenCV 5 moved it out of the main modules). The comparison that
picked the default is in docs/link.md.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["FeatureSet", "FeatureExtractor", "DETECTORS", "person_boxes_mask", "boxes_from_hypotheses"]

DETECTORS = ("orb", "sift", "akaze", "gftt")


@dataclass
class FeatureSet:
    """Interest points of one frame.

    Attributes
    ----------
    pts : ndarray of shape (N, 2), float32
        Pixels (u, v).
    desc : ndarray of shape (N, D)
        Descriptors (uint8 for binary descriptors, float32 for SIFT).
    """

    pts: np.ndarray
    desc: np.ndarray

    def __len__(self) -> int:
        return int(self.pts.shape[0])

    def subset(self, keep: np.ndarray) -> "FeatureSet":
        """The features where the boolean mask ``keep`` (N,) is True."""
        return FeatureSet(self.pts[keep], self.desc[keep])


class FeatureExtractor:
    """Detect interest points and match descriptors between frames.

    Parameters
    ----------
    detector : {"orb", "sift", "akaze", "gftt"}
        ``"gftt"`` is Shi-Tomasi corners with ORB descriptors computed at them.
    n_features : int
        Upper bound on the points per frame (ORB, SIFT; AKAZE keeps its strongest ``n_features``).
    ratio : float
        Lowe's ratio test threshold for the two nearest neighbours.
    grid : (int, int)
        Buckets (columns, rows): the detector over-detects and each bucket keeps its strongest
        ``n_features / (columns * rows)`` points, so weakly textured regions (near ground) get points too.
    """

    def __init__(self, detector: str = "orb", n_features: int = 2000, ratio: float = 0.8,
                 grid: tuple[int, int] = (4, 4)):
        detector = detector.lower()
        if detector not in DETECTORS:
            raise ValueError(f"FeatureExtractor: unknown detector {detector!r}; choose one of {DETECTORS}")
        self.detector_name = detector
        self.n_features = int(n_features)
        self.ratio = float(ratio)
        self.grid = (int(grid[0]), int(grid[1]))
        if self.grid[0] < 1 or self.grid[1] < 1:
            raise ValueError(f"FeatureExtractor: grid must be >= (1, 1); got {grid}")
        over = 4 * self.n_features
        if detector == "orb":
            self._det = cv2.ORB_create(nfeatures=over, scaleFactor=1.2, nlevels=8, fastThreshold=5)
            norm = cv2.NORM_HAMMING
        elif detector == "sift":
            self._det = cv2.SIFT_create(nfeatures=over, contrastThreshold=0.02)
            norm = cv2.NORM_L2
        elif detector == "gftt":
            self._det = cv2.GFTTDetector_create(maxCorners=over, qualityLevel=0.005, minDistance=4,
                                                blockSize=5)
            self._desc = cv2.ORB_create(nfeatures=over)
            norm = cv2.NORM_HAMMING
        else:
            if not hasattr(cv2, "AKAZE_create"):
                raise ValueError("FeatureExtractor: this OpenCV build (%s) has no AKAZE_create (OpenCV 5 "
                                 "moved it to opencv_contrib); use detector='orb' or 'sift'" % cv2.__version__)
            self._det = cv2.AKAZE_create()
            norm = cv2.NORM_HAMMING
        self._matcher = cv2.BFMatcher(norm, crossCheck=False)

    def detect(self, image: np.ndarray, mask: np.ndarray | None = None) -> FeatureSet:
        """Interest points of one image.

        Parameters
        ----------
        image : ndarray of shape (H, W, 3) uint8 BGR, or (H, W) uint8 grey
        mask : ndarray of shape (H, W) bool, optional
            Where points may be detected.
        """
        grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
        m = None if mask is None else (np.asarray(mask, bool).astype(np.uint8) * 255)
        if self.detector_name == "gftt":
            kps = self._det.detect(grey, m)
            kps, desc = self._desc.compute(grey, kps)
        elif self.detector_name == "orb":
            # detect (over-detecting 4x), keep the strongest per bucket, describe only those: the same
            # points and descriptors as detectAndCompute then bucketing (checked bit for bit on stress
            # frames), a quarter less work
            kps = self._det.detect(grey, m)
            if len(kps):
                pts = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)
                keep = self._bucket(pts, np.array([k.response for k in kps], float), grey.shape)
                kps = [kps[i] for i in keep]
            kps, desc = self._det.compute(grey, kps)
        else:
            kps, desc = self._det.detectAndCompute(grey, m)
        if desc is None or len(kps) == 0:
            d = 128 if self.detector_name == "sift" else 32
            dt = np.float32 if self.detector_name == "sift" else np.uint8
            return FeatureSet(np.zeros((0, 2), np.float32), np.zeros((0, d), dt))
        pts = np.array([k.pt for k in kps], np.float32).reshape(-1, 2)
        resp = np.array([k.response for k in kps], float)
        keep = self._bucket(pts, resp, grey.shape)
        return FeatureSet(pts[keep], desc[keep])

    def _bucket(self, pts: np.ndarray, resp: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """Indices of the strongest points per grid cell (at most n_features in all)."""
        gx, gy = self.grid
        H, W = shape
        cell = (np.clip((pts[:, 1] * gy / H).astype(int), 0, gy - 1) * gx
                + np.clip((pts[:, 0] * gx / W).astype(int), 0, gx - 1))
        order = np.lexsort((-resp, cell))
        c_sorted = cell[order]
        start = np.searchsorted(c_sorted, c_sorted, side="left")
        rank = np.arange(len(order)) - start
        per = max(1, self.n_features // (gx * gy))
        return np.sort(order[rank < per])

    def match(self, a: FeatureSet, b: FeatureSet) -> tuple[np.ndarray, np.ndarray]:
        """Ratio-test matches between two feature sets, one-to-one.

        Returns
        -------
        ia, ib : ndarray of shape (M,), int
            Indices into ``a`` and ``b`` of matched pairs.
        """
        empty = (np.zeros(0, int), np.zeros(0, int))
        if len(a) < 2 or len(b) < 2:
            return empty
        knn = self._matcher.knnMatch(a.desc, b.desc, k=2)
        pairs = [(m[0].queryIdx, m[0].trainIdx, m[0].distance) for m in knn
                 if len(m) == 2 and m[0].distance < self.ratio * m[1].distance]
        if not pairs:
            return empty
        arr = np.array(pairs, float)
        # one-to-one: keep the best match for each point of b
        order = np.argsort(arr[:, 2], kind="stable")
        arr = arr[order]
        _, first = np.unique(arr[:, 1], return_index=True)
        arr = arr[np.sort(first)]
        return arr[:, 0].astype(int), arr[:, 1].astype(int)


def boxes_from_hypotheses(hypotheses: dict, n_frames: int, per_frame: int,
                          width_ratio: float = 0.45) -> list[np.ndarray]:
    """Person boxes per frame from detector hypotheses (the strongest ``per_frame`` of each frame; the
    stage's ``boxes_per_frame``).

    A hypothesis stands at pixel (u, v) (the ground under the root) and is ``height_px`` tall.

    Returns
    -------
    list of length n_frames of ndarray (n, 4)
        Boxes ``(u0, v0, u1, v1)`` in pixels.
    """
    out = [np.zeros((0, 4)) for _ in range(n_frames)]
    if hypotheses is None or len(np.atleast_1d(hypotheses.get("frame", []))) == 0:
        return out
    f = np.asarray(hypotheses["frame"], int)
    u = np.asarray(hypotheses["u"], float)
    v = np.asarray(hypotheses["v"], float)
    h = np.asarray(hypotheses.get("height_px", np.full(len(f), 100.0)), float)
    s = np.asarray(hypotheses.get("score", np.ones(len(f))), float)
    order = np.lexsort((-s, f))
    for t in np.unique(f):
        if not 0 <= t < n_frames:
            continue
        sel = order[f[order] == t][:per_frame]
        w = width_ratio * h[sel]
        out[t] = np.stack([u[sel] - w, v[sel] - h[sel], u[sel] + w, v[sel] + 0.05 * h[sel]], axis=1)
    return out


def person_boxes_mask(shape: tuple[int, int], boxes: np.ndarray, margin: float = 0.15) -> np.ndarray:
    """Boolean mask (H, W), False inside the boxes (each grown by ``margin`` of its size)."""
    H, W = shape
    mask = np.ones((H, W), bool)
    for u0, v0, u1, v1 in np.asarray(boxes, float).reshape(-1, 4):
        du, dv = margin * (u1 - u0), margin * (v1 - v0)
        a, b = int(max(0, np.floor(u0 - du))), int(min(W, np.ceil(u1 + du) + 1))
        c, d = int(max(0, np.floor(v0 - dv))), int(min(H, np.ceil(v1 + dv) + 1))
        if a < b and c < d:
            mask[c:d, a:b] = False
    return mask
