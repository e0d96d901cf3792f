"""Cost of the refiner's foot-contact term per objective evaluation, beside baselines in the same run.

Usage: ``python benchmarks/foot_term.py [--frames 120] [--repeats 2000]``

The refiner builds :class:`keypose_flow.feet.FootContactTerm` once per window and calls it at every
objective evaluation, so its per-call cost is what counts. Printed, microseconds per call on one core:

- ``term``: the prebuilt term on (T, B, 3) joints (what the refiner pays per evaluation);
- baseline ``one-off``: :func:`keypose_flow.feet.foot_contact_penalty`, which builds the term on every
  call (what a naive objective would pay);
- baseline ``loop``: the same sums written as a Python loop over the planted (frame, point) pairs;
- ``phase term``: :class:`keypose_flow.feet.PhaseFootTerm` (the labels follow the candidate's phase, the
  walking refiner's default), beside baseline ``phase, built per call`` — the same value from a
  ``FootContactTerm`` built at every call, as ``PhaseFootTerm`` did before 2026-12-18d.

Target: ``term`` under 500 us for a 120-frame window (a Nelder-Mead window evaluation costs tens of
milliseconds, so the term stays under a few per cent of it). This used to be a timing assert in
tests/world/test_feet.py; timing lives here, where a slow machine does not fail the test suite.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from keypose_flow.feet import CLEARANCE, FOOT_BONES, FootContactTerm, PhaseFootTerm, foot_contact_penalty
from keypose_flow.mocap.standard import standard_skeleton


def _loop_penalty(J: np.ndarray, stance: np.ndarray, bones: np.ndarray, fps: float) -> float:
    """The FootContactTerm sums (weights 1) as plain loops: height² of planted points, sliding² of pairs."""
    T = J.shape[0]
    m = stance.reshape(T, 4)
    c = np.tile(np.asarray(CLEARANCE, float), 2)
    h = s = 0.0
    for t in range(T):
        for p in range(4):
            if m[t, p]:
                h += (J[t, bones[p], 2] - c[p]) ** 2
                if t + 1 < T and m[t + 1, p]:
                    d = J[t + 1, bones[p], :2] - J[t, bones[p], :2]
                    s += float(d @ d)
    return h * 25.0 / fps + s * fps / 25.0


def _per_call(fn, repeats: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--repeats", type=int, default=2000)
    a = ap.parse_args(argv)
    sk = standard_skeleton()
    rng = np.random.default_rng(0)
    J = rng.normal(size=(a.frames, sk.n_bones, 3))
    stance = rng.random((a.frames, 2, 2)) < 0.6
    term = FootContactTerm(sk, stance, 25.0)
    bones = np.array([[sk.index(b) for b in pair] for pair in FOOT_BONES]).ravel()
    ref = _loop_penalty(J, stance, bones, 25.0)
    assert np.isclose(term(J), ref) and np.isclose(foot_contact_penalty(J, stance, 25.0, sk), ref), \
        "the three implementations disagree"
    table = rng.random((50, 2, 2)) < 0.6
    phase = np.linspace(0.0, a.frames / 30.0, a.frames)
    pterm = PhaseFootTerm(sk, table, 25.0, 0.02, 0.05, previous=(J[0], 0.0))

    def built_per_call():
        return FootContactTerm.from_sigmas(sk, pterm.labels(phase), 25.0, sigma_height=0.02, sigma_speed=0.05,
                                           previous=pterm.previous)(J)

    assert pterm(J, phase) == built_per_call(), "PhaseFootTerm differs from the term built per call"
    rows = [("term (prebuilt, what the refiner calls)", _per_call(lambda: term(J), a.repeats)),
            ("phase term (PhaseFootTerm, the walking default)", _per_call(lambda: pterm(J, phase), a.repeats)),
            ("baseline: phase, FootContactTerm built per call", _per_call(built_per_call, a.repeats)),
            ("baseline: one-off foot_contact_penalty", _per_call(lambda: foot_contact_penalty(J, stance, 25.0, sk),
                                                                 max(a.repeats // 10, 10))),
            ("baseline: Python loop", _per_call(lambda: _loop_penalty(J, stance, bones, 25.0),
                                                max(a.repeats // 100, 5)))]
    print(f"foot-contact term, {a.frames} frames x {sk.n_bones} bones, {int(stance.sum())} planted points")
    print("| implementation | us/call |")
    print("|---|---:|")
    for name, s in rows:
        print(f"| {name} | {s * 1e6:.0f} |")
    print(f"target: term < 500 us/call -> {'met' if rows[0][1] < 5e-4 else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
