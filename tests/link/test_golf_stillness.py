"""Still holds of the golf linker: frame-difference motion of the golfer's box, still runs, and the
address / finish taken from them."""
import numpy as np
import pytest

from keypose_flow.linking.golf import GolfParams, link_golf
from keypose_flow.linking.stillness import box_motion, moving_before_after, still_runs


def _video(still_until=20, move_until=50, n=71, seed=0):
    """Noisy static background (σ 3 levels); a bright square moves only in frames [still_until, move_until)."""
    rng = np.random.default_rng(seed)
    fr = np.clip(100 + rng.normal(0, 3, (n, 80, 80)), 0, 255).astype(np.uint8)
    for t in range(n):
        x = 20 + int(np.clip(t, still_until, move_until) - still_until)   # x stops when the motion stops
        fr[t, 30:50, x:x + 15] = 220
    return fr


def test_box_motion_and_still_runs_find_the_holds_under_noise():
    m = box_motion(_video(), (0, 0, 80, 80))
    assert m.shape == (71,)
    assert m[:20].max() < 0.005 and m[22:50].min() > 0.005      # noise is not motion
    runs = still_runs(m, 25.0)
    assert len(runs) == 2
    (a0, b0), (a1, b1) = runs
    assert a0 == 0 and 19 <= b0 <= 20 and 50 <= a1 <= 51 and b1 == 70


def test_still_runs_shorter_than_min_duration_are_dropped_and_flat_motion_has_none():
    m = np.r_[np.zeros(3), np.ones(20), np.zeros(30)]
    assert still_runs(m, 25.0, min_duration=0.25) == [(23, 52)]
    assert still_runs(np.zeros(30), 25.0) == []
    with pytest.raises(ValueError, match="finite"):
        still_runs(np.array([0.0, np.nan]), 25.0)


def test_moving_before_after_is_normalised():
    m = np.r_[np.zeros(20), np.ones(20)]
    before, after = moving_before_after(m, 25.0, 0.2)
    assert before[10] == 0 and after[30] == 1
    assert after[15] > 0 and before[15] == 0      # motion starts just after frame 15


def _swing():
    # address held still in 0-19 (weaker templates), a look-alike address in the swing at 35 (the
    # impact), two tops, the finish held in 51-70
    rows = [(f, 0, 0.50) for f in (5, 10, 15, 18)] + [(35, 0, 0.56), (28, 1, 0.55), (40, 1, 0.60)] \
        + [(f, 2, 0.55) for f in (53, 56, 60)]
    f, k, s = (np.array(c) for c in zip(*rows))
    hyp = {"frame": f.astype(int), "key": k.astype(int), "score": s.astype(float)}
    return hyp, np.zeros((len(f), 2)), np.zeros(len(f))


def test_the_address_is_the_end_of_the_still_hold_not_the_look_alike_in_the_swing():
    hyp, xy, hd = _swing()
    names = ["address", "top", "finish"]
    plain = link_golf(hyp, xy, hd, 25.0, names, GolfParams())
    assert plain.frame.tolist()[0] == 35                 # scores alone: the look-alike wins
    m = box_motion(_video(), (0, 0, 80, 80))
    tr = link_golf(hyp, xy, hd, 25.0, names, GolfParams(), motion=m)
    assert 19 <= tr.frame[0] <= 20                        # the hold's last still frame
    assert tr.frame[1] in (28, 40)
    assert 50 <= tr.frame[2] <= 51                        # the finish hold's first still frame
    off = link_golf(hyp, xy, hd, 25.0, names, GolfParams(hold_weight=0.0), motion=m)
    assert off.frame.tolist() == plain.frame.tolist()


def test_motion_of_the_wrong_length_is_refused():
    hyp, xy, hd = _swing()
    with pytest.raises(ValueError, match="one value per frame"):
        link_golf(hyp, xy, hd, 25.0, ["address", "top", "finish"], GolfParams(), motion=np.zeros(10))
