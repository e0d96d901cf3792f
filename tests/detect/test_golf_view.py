"""keypose_flow.detect.golf_view: a golf key posture's view between the bank's 45° views."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.detect.golf_view import neighbour_templates, view_offset
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.motion_model import load_shipped

TAU = 12.0


@pytest.fixture(scope="module")
def golf_bank():
    return build_bank(load_shipped("golf"), standard_body(),
                      BankConfig(keys=["address"], n_scales=1, n_samples=1, n_variations=0, n_clutter=0,
                                 weights="uniform"), 0)


def _distances_of(bank, t: int, x: int, y: int, shape=(160, 120)) -> np.ndarray:
    """Distance images (3 · n_bins, H, W) whose edges are template ``t``'s own points at anchor (x, y)."""
    p = bank.points
    a, b = p.start[t], p.start[t + 1]
    D = np.full((p.n_channels,) + shape, TAU, np.float32)
    for c in range(p.n_channels):
        m = p.channel[a:b] == c
        if not m.any():
            continue
        img = np.full(shape, 255, np.uint8)
        yy, xx = y + p.dy[a:b][m], x + p.dx[a:b][m]
        ok = (yy >= 0) & (yy < shape[0]) & (xx >= 0) & (xx < shape[1])
        img[yy[ok], xx[ok]] = 0
        D[c] = np.minimum(cv2.distanceTransform(img, cv2.DIST_L2, 3), TAU)
    return D


def test_neighbours_are_the_views_45_degrees_either_side(golf_bank):
    b = golf_bank
    t = int(np.flatnonzero(b.view == 3)[0])           # the face-on view (0°)
    m, p, step = neighbour_templates(b, t)
    assert b.view[m] == 2 and b.view[p] == 4
    assert np.isclose(step, np.radians(45.0))
    t0 = int(np.flatnonzero(b.view == 0)[0])          # -135°: its neighbours wrap round to 180° and -90°
    m, p, _ = neighbour_templates(b, t0)
    assert b.view[m] == 7 and b.view[p] == 1


def test_the_offset_points_to_the_view_that_matches(golf_bank):
    b = golf_bank
    t = int(np.flatnonzero(b.view == 3)[0])
    m, p, step = neighbour_templates(b, t)
    x, y = 60, 130
    # the image is the +45° view's silhouette: the match of the 0° template moves toward it, half-way
    off, c = view_offset(_distances_of(b, p, x, y), b, t, x, y, TAU)
    assert c[2] < c[0] and off > 0.25 * step and off <= 0.5 * step + 1e-9
    off, c = view_offset(_distances_of(b, m, x, y), b, t, x, y, TAU)
    assert c[0] < c[2] and off < -0.25 * step
    # its own silhouette: the template's view stays within a few degrees
    off, c = view_offset(_distances_of(b, t, x, y), b, t, x, y, TAU)
    assert c[1] <= c.min() + 1e-9 and abs(off) < np.radians(12.0)
