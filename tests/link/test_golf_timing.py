"""linker/golf_pair: held keys, the tempo-free timing term and strong-over-long chains."""
import numpy as np

from keypose_flow.linking import GolfParams, link_golf

PHASES = [0.0, 0.45, 1.0]          # address, top, finish (the shipped golf model's key phases)


def _hyp(rows):
    """rows: (frame, x, y, heading, score, key, u, v) -> hypotheses, ground xy, heading."""
    a = np.array(rows, float)
    n = len(a)
    h = {"frame": a[:, 0].astype(int), "score": a[:, 4], "key": a[:, 5].astype(int),
         "alpha": np.zeros((n, 5)), "u": a[:, 6], "v": a[:, 7], "height_px": np.full(n, 100.0),
         "key_names": np.array(["address", "top", "finish"])}
    return h, a[:, 1:3], a[:, 3]


def _swing(address_hold=range(5, 41, 5), top=62, finish=90, top_score=0.8):
    rows = [(f, 0.0, 0.0, 0.0, 0.9 - 0.01 * (i % 2), 0, 160, 170) for i, f in enumerate(address_hold)]
    rows += [(top, 0.02, -0.15, 0.0, top_score, 1, 158, 170),
             (finish, 0.05, 0.22, 0.0, 0.88, 2, 163, 170)]
    return rows


def _frames(tr, h):
    return [int(h["frame"][i]) for i in tr.hypothesis]


def test_address_is_the_end_of_its_hold():
    h, xy, hd = _hyp(_swing())
    tr = link_golf(h, xy, hd, 25.0, list(h["key_names"]), GolfParams(key_phases=PHASES))
    assert _frames(tr, h) == [40, 62, 90]
    # the hold carries its best score (0.9) to its end
    off = link_golf(h, xy, hd, 25.0, list(h["key_names"]),
                    GolfParams(key_phases=PHASES, hold_ratio=0, timing_sigma=0))
    assert _frames(off, h)[0] < 40           # without holds and timing any frame of the hold may win


def test_hold_does_not_cross_a_weaker_takeaway_or_another_view():
    rows = _swing()
    rows.append((45, 0.0, 0.0, 0.0, 0.6, 0, 160, 171))            # takeaway: address-like but weak
    rows.append((44, 0.0, 0.0, np.deg2rad(45), 0.9, 0, 160, 170))  # another view of the template
    h, xy, hd = _hyp(rows)
    tr = link_golf(h, xy, hd, 25.0, list(h["key_names"]), GolfParams(key_phases=PHASES))
    assert _frames(tr, h)[0] == 40


def test_timing_rejects_a_top_inside_the_address_hold():
    rows = _swing(top_score=0.7)
    rows.append((22, 0.0, 0.0, 0.0, 0.85, 1, 160, 170))           # a "top" during the address hold
    h, xy, hd = _hyp(rows)
    names = list(h["key_names"])
    assert _frames(link_golf(h, xy, hd, 25.0, names, GolfParams(key_phases=PHASES)), h) == [40, 62, 90]
    # the timing term alone (holds off) rejects it too; without both the stronger early top wins
    no_hold = GolfParams(key_phases=PHASES, hold_ratio=0)
    assert 22 not in _frames(link_golf(h, xy, hd, 25.0, names, no_hold), h)
    no_timing = GolfParams(key_phases=PHASES, hold_ratio=0, timing_sigma=0)
    assert 22 in _frames(link_golf(h, xy, hd, 25.0, names, no_timing), h)


def test_timing_is_tempo_free():
    """The same swing three times slower (a slow-motion clip) links the same keys."""
    rows = [(3 * r[0],) + r[1:] for r in _swing(address_hold=range(2, 14, 2), top=21, finish=30)]
    rows.append((3 * 8, 0.0, 0.0, 0.0, 0.85, 1, 160, 170))
    h, xy, hd = _hyp(rows)
    tr = link_golf(h, xy, hd, 25.0, list(h["key_names"]), GolfParams(key_phases=PHASES, hold_gap=0.5))
    assert _frames(tr, h) == [36, 63, 90]


def test_strong_pair_beats_a_longer_chain_of_clutter():
    rows = _swing(address_hold=[40], top=62)
    rows = [r for r in rows if r[5] != 1]                          # the golfer's top is missed
    rows += [(38, 1.7, 0.6, 0.0, 0.57, 0, 200, 220), (60, 1.7, 0.6, 0.0, 0.57, 1, 200, 220),
             (88, 1.7, 0.6, 0.0, 0.56, 2, 200, 220)]               # weak clutter, well timed
    rows += [(f, 3.0, 2.0, 1.0, 0.5 + 0.01 * (f % 7), f % 3, 10 + f, 10) for f in range(0, 110, 3)]
    h, xy, hd = _hyp(rows)
    tr = link_golf(h, xy, hd, 25.0, list(h["key_names"]), GolfParams(key_phases=PHASES))
    assert _frames(tr, h) == [40, 90]


def test_key_phases_must_match_the_order():
    h, xy, hd = _hyp(_swing())
    import pytest
    with pytest.raises(ValueError, match="key_phases"):
        link_golf(h, xy, hd, 25.0, list(h["key_names"]), GolfParams(key_phases=[0.0, 1.0]))
