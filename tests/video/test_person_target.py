"""The target person among the HOG tracks and the resize that fits her to the templates (#16):

- a walker seen in few whole-frame searches beats a standing person seen in every one, because her shape
  changes (legs swinging) and the standing person's does not (`articulation`); on the stress world the
  old rank (persistence x motion against the background) chose standing distractors (w33, w35, w38);
- a person already inside the templates' height range is not resized, one outside only as far as the
  range's edge (`resize_policy`; before, every walker was fitted to 72 px: w05's 61 px walker was
  enlarged 1.47x and broke).
"""
import cv2
import numpy as np
import pytest

from keypose_flow.persons import tracks as tracks_mod
from keypose_flow.persons.fit import resize_policy
from keypose_flow.persons.tracks import PersonConfig, articulation, track_person

T, H, W = 60, 240, 320


def _scene(seed: int = 0):
    """Static camera: textured background, a rigid standing 'person' at u = 250 and a walker at u ~ 90
    whose two legs swing (period 28 frames) while she drifts slowly towards the camera."""
    rng = np.random.default_rng(seed)
    bg = cv2.GaussianBlur(rng.integers(0, 255, (H, W, 3), dtype=np.uint8), (5, 5), 0)
    block = rng.integers(40, 220, (100, 36, 3), dtype=np.uint8)
    frames, walker, stander = [], [], []
    for t in range(T):
        f = bg.copy()
        f[90:190, 232:268] = block                              # rigid, same pixels every frame
        stander.append([232, 90, 268, 190])
        cu, top = 90 + 0.2 * t, 90.0
        hip = (int(cu), int(top + 55))
        cv2.rectangle(f, (int(cu) - 12, int(top)), (int(cu) + 12, int(top) + 55), (30, 30, 200), -1)
        a = 0.7 * np.sin(2 * np.pi * t / 28.0)
        for ang in (a, -0.3 * a):                               # the two legs out of phase
            foot = (int(hip[0] + 45 * np.sin(ang)), int(hip[1] + 45 * np.cos(ang)))
            cv2.line(f, hip, foot, (200, 40, 40), 9)
        walker.append([cu - 22, top, cu + 22, top + 100])
        frames.append(f)
    return np.stack(frames), np.asarray(walker, float), np.asarray(stander, float)


def _hog_window(box):
    """The HOG window whose person box (height 0.8, width 0.5, centre 0.02 lower) is ``box``."""
    b = np.asarray(box, float)
    h, w = (b[3] - b[1]) / 0.8, (b[2] - b[0]) / 0.5
    cu, cv = (b[0] + b[2]) / 2, (b[1] + b[3]) / 2 - 0.02 * h
    return np.array([cu - w / 2, cv - h / 2, cu + w / 2, cv + h / 2])


def test_articulation_tells_a_walker_from_a_rigid_person():
    frames, walker, stander = _scene()
    a_walk = [articulation(frames, t, walker[t]) for t in range(0, 50, 10)]
    a_stand = [articulation(frames, t, stander[t]) for t in range(0, 50, 10)]
    # a walker's shape changes at most phases of the gait (less where the legs pass each other); a
    # rigid thing's does not at all
    assert np.median(a_walk) > 0.3 and min(a_walk) > 0.2 and max(a_stand) < 0.05, (a_walk, a_stand)


def test_target_is_the_articulating_walker_not_the_most_persistent_standing_person(monkeypatch):
    frames, walker, stander = _scene()
    key = {frames[t].tobytes(): t for t in range(T)}
    seen_walker = {0, 30, 59}                                  # HOG finds her in 3 of 7 searches

    def fake(img, s, cfg, min_h=0.0, max_h=np.inf):
        t = key.get(np.ascontiguousarray(img).tobytes())
        if t is None:                                          # searches around the target: nobody
            return np.zeros((0, 4)), np.zeros(0)
        boxes = [_hog_window(stander[t])]
        scores = [1.0]
        if t in seen_walker:
            boxes.append(_hog_window(walker[t]))
            scores.append(0.5)
        return np.asarray(boxes), np.asarray(scores)

    monkeypatch.setattr(tracks_mod, "_detect_scaled", fake)
    cfg = PersonConfig(foreground=False, follow_misses=0)
    tr = track_person(frames, cfg)
    assert tr.success and len(tr.tracks) == 2
    c = (tr.boxes[:, 0] + tr.boxes[:, 2]) / 2
    assert np.nanmedian(np.abs(c - (walker[:, 0] + walker[:, 2]) / 2)) < 5, tr.message
    # without the articulation rule the standing person (seen in every search) wins
    old = track_person(frames, PersonConfig(foreground=False, follow_misses=0, prefer_articulating=False))
    c_old = (old.boxes[:, 0] + old.boxes[:, 2]) / 2
    assert np.nanmedian(np.abs(c_old - 250)) < 5


@pytest.mark.parametrize("h, expected", [(61, 1.0), (90, 1.0), (113, 1.0), (50, 61 / 50), (226, 0.5),
                                         (15, 3.0)])
def test_resize_keeps_a_person_inside_the_templates_range(h, expected):
    boxes = np.tile([10.0, 20.0, 10.0 + 0.4 * h, 20.0 + h], (5, 1))
    boxes[2] = np.nan
    assert resize_policy(boxes, 72.0, keep=(61.0, 113.0), max_scale=3.0) == pytest.approx(expected)
    # without a range every person is fitted to fit_px (the behaviour before)
    assert resize_policy(boxes, 72.0, keep=None, max_scale=3.0) == pytest.approx(min(72.0 / h, 3.0))


def test_source_video_keeps_the_range_by_default():
    from plugins.source.video import Params
    assert list(Params().keep_px) == [61.0, 72.0]
    with pytest.raises(ValueError):
        resize_policy(np.ones((2, 4)), 72.0, keep=(100.0, 50.0))
