"""Benchmark of the moving-camera background builder (``keypose_flow.refine.background``).

    python benchmarks/background.py                 # 40 frames of a synthetic walk, follow camera
    python benchmarks/background.py --frames 100 --repeats 3

Times ``homography_mosaic`` per frame (the registration's H_pair from the ground truth, person masks
from the ground truth's ``person_mask``, as the plugin passes the initial poses' masks) with today's
kernels and, in the same run, with the code path before issue 18 (``np.sort`` along the sample axis in
``masked_median``, two full medians per frame with person masks, the median of the (N, 3) ratio array
in ``match_gain``; copied below); checks that both give the same backgrounds, and prints the time of each part of a frame.

Times: process CPU seconds beside wall seconds, best of ``--repeats`` runs; the load average is
printed (2 cores shared by several agents).
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

from keypose_flow.refine import background as bgmod  # noqa: E402
from keypose_flow.refine.oracle import registration_from_groundtruth  # noqa: E402
from keypose_flow.scenes.synth import SynthConfig, synthesize  # noqa: E402


def masked_median_sort(stack, valid):
    """Baseline: float32 copy, invalid samples to +inf, np.sort along the sample axis."""
    x = stack.astype(np.float32)
    x[~valid] = np.inf
    x.sort(axis=0)
    count = valid.sum(axis=0)
    idx = np.maximum(count - 1, 0) // 2
    med = np.take_along_axis(x, idx[None, :, :, None].repeat(x.shape[-1], axis=-1), axis=0)[0]
    med[count == 0] = np.nan
    return med, count


def match_gain_2d(background, frame, valid=None, min_level=20.0):
    """Baseline: the median along axis 0 of the (N, 3) float32 ratio array."""
    b = background.astype(np.float32)
    f = frame.astype(np.float32)
    ok = (b > min_level).all(axis=-1)
    if valid is not None:
        ok &= valid
    if ok.sum() < 100:
        return background.copy()
    g = np.clip(np.median(f[ok] / b[ok], axis=0), 0.5, 2.0)
    return cv2.transform(background, np.diag(g.astype(np.float32)))


def homography_mosaic_before(frames, H_pair, k=6, step=3, min_samples=3, gain=True, person_masks=None):
    """Baseline: ``homography_mosaic`` as it was before issue 18 (two full masked medians per frame
    with person masks, the baseline kernels above)."""
    T, h, w, _ = frames.shape
    hsv = np.stack([cv2.cvtColor(f, cv2.COLOR_BGR2HSV) for f in frames])
    ones = np.ones((h, w), np.uint8)
    out = np.empty_like(frames)
    base = np.arange(-k, k + 1) * step
    for i in range(T):
        offs = base[(i + base >= 0) & (i + base < T)]
        Hs = bgmod.relative_homographies(H_pair, i, offs)
        stack = np.empty((len(offs), h, w, 3), np.uint8)
        valid = np.empty((len(offs), h, w), bool)
        free = np.ones((len(offs), h, w), bool) if person_masks is not None else None
        for n, (o, H) in enumerate(zip(offs, Hs)):
            if o == 0:
                stack[n] = hsv[i]
                valid[n] = True
                if free is not None:
                    free[n] = ~person_masks[i]
                continue
            warped = cv2.warpPerspective(frames[i + o], H, (w, h), flags=cv2.INTER_LINEAR,
                                         borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            stack[n] = cv2.cvtColor(warped, cv2.COLOR_BGR2HSV)
            m = cv2.warpPerspective(ones, H, (w, h), flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            valid[n] = cv2.erode(m, np.ones((3, 3), np.uint8)) > 0
            if free is not None:
                pm = cv2.warpPerspective(person_masks[i + o].astype(np.uint8), H, (w, h),
                                         flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                                         borderValue=0)
                free[n] = pm == 0
        med, count = masked_median_sort(stack, valid)
        few = count < min_samples
        med[few] = hsv[i][few]
        if free is not None:
            med_f, count_f = masked_median_sort(stack, valid & free)
            ok = count_f >= min_samples
            med[ok] = med_f[ok]
        bgr = cv2.cvtColor(np.clip(np.round(med), 0, 255).astype(np.uint8), cv2.COLOR_HSV2BGR)
        out[i] = match_gain_2d(bgr, frames[i], valid=~few) if gain else bgr
    return out


def best_of(fn, repeats):
    best_c = best_w = np.inf
    out = None
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fn()
        best_c = min(best_c, time.process_time() - c0)
        best_w = min(best_w, time.perf_counter() - w0)
    return out, best_c, best_w


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores shared)")
    sc = synthesize(SynthConfig(activity="walking", camera="follow", n_frames=a.frames, seed=a.seed)).artefact()
    frames = np.asarray(sc["frames"])
    gt = sc["groundtruth"]
    H_pair = registration_from_groundtruth(gt, static=False)["H_pair"]
    masks = cv2.dilate(np.asarray(gt["person_mask"], np.uint8).reshape(-1, frames.shape[2]),
                       np.ones((13, 13), np.uint8)).reshape(gt["person_mask"].shape) > 0
    T = len(frames)
    print(f"{T} frames {frames.shape[2]}x{frames.shape[1]}, k=6 neighbours each side, step 3, person masks")

    def run():
        return bgmod.homography_mosaic(frames, H_pair, person_masks=masks)

    new, c_new, w_new = best_of(run, a.repeats)
    old, c_old, w_old = best_of(lambda: homography_mosaic_before(frames, H_pair, person_masks=masks),
                                a.repeats)
    print("== homography_mosaic, ms per frame (CPU; wall in brackets) ==")
    print(f"  before (np.sort, 2 full medians, 2-D gain median): {1e3 * c_old / T:6.1f} ({1e3 * w_old / T:6.1f})")
    print(f"  now (sorting network, 1 full median, 1-D medians): {1e3 * c_new / T:6.1f} ({1e3 * w_new / T:6.1f})  "
          f"x{c_old / c_new:.2f}")
    print(f"  outputs identical: {np.array_equal(old, new)} (max |diff| "
          f"{int(np.abs(old.astype(int) - new.astype(int)).max())} levels)")

    # parts of one frame's work
    i = T // 2
    base = np.arange(-6, 7) * 3
    offs = base[(i + base >= 0) & (i + base < T)]
    Hs = bgmod.relative_homographies(H_pair, i, offs)
    h, w = frames.shape[1:3]
    hsv = cv2.cvtColor(frames[i], cv2.COLOR_BGR2HSV)

    def warps():
        st = np.empty((len(offs), h, w, 3), np.uint8)
        va = np.empty((len(offs), h, w), bool)
        ones = np.ones((h, w), np.uint8)
        for n, (o, H) in enumerate(zip(offs, Hs)):
            wp = cv2.warpPerspective(frames[i + o], H, (w, h), flags=cv2.INTER_LINEAR)
            st[n] = cv2.cvtColor(wp, cv2.COLOR_BGR2HSV)
            m = cv2.warpPerspective(ones, H, (w, h), flags=cv2.INTER_NEAREST)
            va[n] = cv2.erode(m, np.ones((3, 3), np.uint8)) > 0
            cv2.warpPerspective(masks[i + o].astype(np.uint8), H, (w, h), flags=cv2.INTER_NEAREST)
        return st, va

    reps = 10
    (st, va), c, _ = best_of(lambda: [warps() for _ in range(reps)][-1], 1)
    print(f"== one frame's parts, ms (CPU) ==\n  warps + HSV + masks ({len(offs)} neighbours): {1e3 * c / reps:6.2f}")
    for name, fn in (("masked_median, np.sort", masked_median_sort), ("masked_median, network", bgmod.masked_median)):
        _, c, _ = best_of(lambda: [fn(st, va) for _ in range(reps)], 1)
        print(f"  {name:28s} {1e3 * c / reps:6.2f}  (twice a frame before, once now)")
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)
    for name, fn in (("match_gain, 2-D median", match_gain_2d), ("match_gain, 1-D medians", bgmod.match_gain)):
        _, c, _ = best_of(lambda: [fn(bgr, frames[i]) for _ in range(reps)], 1)
        print(f"  {name:28s} {1e3 * c / reps:6.2f}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
