"""``track_height_hi_front``: within the person track, front and back templates taller than this multiple of
her box are not matched (HOG's box spans a toward / away walker's whole height, 1.04-1.11 of it, against
0.70-0.95 seen from the side; stress w29 kept front templates 1.27-1.55x her height)."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.detect.detector import DetectorConfig, search_regions
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.motion_model import load_shipped


@pytest.fixture(scope="module")
def bank():
    return build_bank(load_shipped("walking"), standard_body(), BankConfig(keys=["left_front"], views="eight"), 0)


def _scale_sil(bank):
    sil = (bank.bbox[:, 3] - bank.bbox[:, 1]).astype(float)
    scales = np.unique(bank.scale)
    med = np.array([np.median(sil[bank.scale == k]) for k in scales])
    return med[np.searchsorted(scales, bank.scale)]


def test_front_templates_are_capped_and_side_ones_are_not(bank):
    sil = _scale_sil(bank)
    frontal = np.abs(np.cos(bank.view_angle)) > 0.92
    assert frontal.any() and (~frontal).any()
    h = float(np.median(sil)) / 1.2                              # several scales between 1.0 and 1.45 x the box
    boxes = np.array([[100.0, 50.0, 100.0 + 0.4 * h, 50.0 + h]] * 3)
    base = search_regions(boxes, bank, DetectorConfig(), (240, 320))[1]
    off = search_regions(boxes, bank, DetectorConfig(track_height_hi_front=0.0), (240, 320))[1]
    cap = search_regions(boxes, bank, DetectorConfig(track_height_hi_front=1.1), (240, 320))[1]
    for b, o, c in zip(base, off, cap):
        assert np.array_equal(b, o)                              # 0: as before
        r = sil[c] / h
        assert np.all(r[frontal[c]] <= 1.1 + 1e-9)               # no tall front / back template
        # side and three-quarter templates keep every scale the default allows, front ones lose the tall ones
        assert set(b[~frontal[b]]) == set(c[~frontal[c]])
        dropped = np.setdiff1d(b, c)
        assert len(dropped) and frontal[dropped].all() and np.all(sil[dropped] / h > 1.1)


def test_front_cap_never_leaves_a_frame_without_templates(bank):
    sil = _scale_sil(bank)
    h = float(sil.min()) / 1.3                                   # every scale is > 1.1 x the box
    boxes = np.array([[100.0, 50.0, 100.0 + 0.4 * h, 50.0 + h]])
    cap = search_regions(boxes, bank, DetectorConfig(track_height_hi_front=1.1), (240, 320))[1]
    base = search_regions(boxes, bank, DetectorConfig(), (240, 320))[1]
    assert len(cap[0]) and len(cap[0]) <= len(base[0])
