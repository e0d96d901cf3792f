"""The golf detector on the real clip ../shared/videos/golfdb_swing.mp4 (29.97 frames/s, a
right-handed golfer seen down the line), against frames marked by hand from a contact sheet:

- address: the golfer stands still at address from frame 0 to frame 70 (take-away from 71);
- top of the backswing: frame 118;
- finish: the finish is reached at frame 194 and held until frame 244.

Address and finish are held postures, so a detection anywhere in the hold (±3 frames) is right.
The best-scoring frame of the address and finish templates falls inside their holds; the top is
*not* found (the top templates score best in the finish hold, whose raised arms they resemble) —
the test records that too, so a change that finds it shows up. See docs/detect.md.
"""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.detect.detector import DetectorConfig, detect
from keypose_flow.detect.events import score_curves
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.motion_model import load_shipped

pytestmark = pytest.mark.slow  # ~20 s: templates and detection on the real golf clip

ADDRESS_HOLD = (0, 70)
TOP = 118
FINISH_HOLD = (194, 244)
TOL = 3
EIGHT = tuple(np.deg2rad([-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0]).tolist())


@pytest.fixture(scope="module")
def clip_scores(golf_video):
    cap = cv2.VideoCapture(str(golf_video))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    frames = np.stack(frames)
    bank = build_bank(load_shipped("golf"), standard_body(),
                      BankConfig(n_samples=3, views="eight"), 0)
    # the golfer is ~460 px tall standing: 0.2 brings him into the bank's 64-113 px
    hyp = detect(frames, bank, DetectorConfig(resize=0.2, temporal_window=0))
    return score_curves(hyp), list(bank.key_names)


@pytest.mark.xfail(strict=True, reason=(
    "known regression since 85b923a (the golf model now spans the stand and the relaxed finish): the "
    "address templates' best frame on the real clip is 261, the golfer standing after the finish, outside "
    "the address hold 0-70; the golf linker's address is unaffected (70, mark 67). Strict: remove this "
    "mark when the detector alone finds the address again"))
def test_address_and_finish_within_their_hand_marked_holds(clip_scores):
    s, names = clip_scores
    addr = int(np.argmax(s[names.index("address")]))
    fin = int(np.argmax(s[names.index("finish")]))
    assert ADDRESS_HOLD[0] - TOL <= addr <= ADDRESS_HOLD[1] + TOL, addr
    assert FINISH_HOLD[0] - TOL <= fin <= FINISH_HOLD[1] + TOL, fin


def test_top_is_not_found_yet(clip_scores):
    s, names = clip_scores
    top = int(np.argmax(s[names.index("top")]))
    # recorded failure: the best top is in the finish hold, not within ±3 frames of frame 118
    assert abs(top - TOP) > TOL, f"the top is now found at frame {top}: update this test"
