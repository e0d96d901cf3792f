"""Diagnostics of the initializer and the refiners: raised when meaningful, once per stage run."""
import numpy as np
import pytest

from keypose_flow.artefacts import Registration
from keypose_flow.engine.stage import Context
from keypose_flow.refine.oracle import track_artefact
from keypose_flow.refine.diagnostics import window_outcomes
from keypose_flow.refine.result import BUDGET_EXHAUSTED, CONVERGED, RefineResult
from keypose_flow.refine.windows import FixedParameters, TrackRefinement
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer


@pytest.fixture(scope="module")
def walking_model():
    from keypose_flow.motion_model import load_shipped
    return load_shipped("walking")


def run_init(model, frames, T=200):
    frames = np.asarray(frames)
    K = len(frames)
    track = track_artefact(frames, np.stack([frames * 0.05, np.zeros(K)], -1), np.zeros(K),
                           np.zeros((K, len(model.eigenvalues))), np.zeros(K, int))
    ctx = Context("init")
    InterpolateInitializer().run({"track": track, "motion_model": model.to_artefact(),
                                  "registration": Registration.static_camera(T, np.eye(3)).to_artefact()},
                                 InterpolateInitializer.Params(), ctx)
    return ctx.diagnostics


def test_cycle_concatenation_is_reported(walking_model):
    d = run_init(walking_model, [5, 33, 61, 145, 173])          # one gap of three cycles
    codes = [x.code for x in d]
    assert codes == ["cycle_concatenation"]
    assert d[0].details["frames"] == [[61, 145]] and d[0].details["extra_cycles"] == [2]
    assert d[0].details["median_gap"] == 28.0
    assert run_init(walking_model, [5, 33, 61, 89, 117]) == []  # regular gaps: silence


def test_too_few_detections(walking_model):
    assert [x.code for x in run_init(walking_model, [40])] == ["few_detections"]
    with pytest.raises(ValueError, match="no detection"):
        run_init(walking_model, np.zeros(0, int))


def fake_refinement(traces, n_evals, alphas, method="nelder_mead", budget=300):
    res = [RefineResult(x=np.zeros(1), fun=float(np.min(t)), success=n < budget,
                        status=CONVERGED if n < budget or method == "particle" else BUDGET_EXHAUSTED,
                        message="", nfev=n, nit=n // 2, budget=budget, method=method,
                        trace=np.asarray(t, float)) for t, n in zip(traces, n_evals)]
    T = 10 * len(traces) + 1
    alpha = np.repeat(np.asarray(alphas, float), 10, axis=0)
    alpha = np.concatenate([alpha, alpha[-1:]])
    return TrackRefinement(phase=np.zeros(T), alpha=alpha, root_xy=np.zeros((T, 2)), heading=np.zeros(T),
                           trace=np.concatenate(traces), n_evals=sum(n_evals), results=res,
                           windows=[(10 * k, 10 * k + 10) for k in range(len(traces))])


EIGENVALUES = np.array([1.0, 1.0])


def findings(res):
    out = window_outcomes(res.results, res.windows, res.alpha, np.zeros_like(res.alpha), EIGENVALUES, 0.01)
    return out, out.findings()


def test_refiner_diagnostics_are_aggregated():
    flat_cap = np.r_[100.0, np.linspace(90, 50, 200), np.full(99, 50.0)]    # at the cap, converged
    improving = np.r_[100.0, np.linspace(99, 20, 299)]                     # at the cap, still going
    near = np.r_[100.0, np.full(299, 99.9)]                                # barely moved
    res = fake_refinement([flat_cap, improving, improving, near], [300] * 4,
                          [[0, 0], [0, 0], [0, 0], [5.0, 0]])
    s, found = findings(res)
    by = {d.code: d for d in found}
    assert sorted(by) == ["refine_budget_exhausted", "refine_near_start", "refine_on_bound"]
    assert len(found) == 3                                                # one per kind, not per window
    assert by["refine_budget_exhausted"].details["windows"] == ["10..20", "20..30"]
    assert "nelder_mead evaluation cap (300)" in by["refine_budget_exhausted"].message
    assert by["refine_near_start"].details["windows"] == ["30..40"]
    assert by["refine_on_bound"].details["windows"] == ["30..40"]
    assert s.at_cap.all()
    # a converged run at the cap is not worth a warning; the particle refiner's budget is fixed, so
    # spending it is no exhaustion; a simplex that converged before its cap is not at the cap
    assert findings(fake_refinement([flat_cap], [300], [[0, 0]]))[1] == []
    assert findings(fake_refinement([improving], [300], [[0, 0]], method="particle"))[1] == []
    s, found = findings(fake_refinement([improving], [300], [[0, 0]], budget=400))
    assert found == [] and not s.at_cap.any()


def test_fixed_parameters():
    f = FixedParameters(lambda x: float(x @ np.arange(4)), np.array([1.0, 2, 3, 4]),
                        np.array([True, False, True, False]))
    np.testing.assert_array_equal(f.expand(np.array([10.0, 30])), [10, 2, 30, 4])
    assert f(np.array([0.0, 0])) == 2 + 12


def test_every_other_detection_missing_is_two_cycles_per_gap(walking_model):
    """All gaps two cycles long (56 frames, 2.8 m walked, stride ~1.5 m): the frames alone cannot tell,
    the distance walked can."""
    frames = np.array([5, 61, 117, 173])
    d = run_init(walking_model, frames)
    assert [x.code for x in d] == ["cycle_concatenation"]
    assert d[0].details["extra_cycles"] == [1, 1, 1] and abs(d[0].details["frames_per_cycle"] - 28) < 1e-6
    K = len(frames)
    track = track_artefact(frames, np.stack([frames * 0.05, np.zeros(K)], -1), np.zeros(K),
                           np.zeros((K, len(walking_model.eigenvalues))), np.zeros(K, int))
    inputs = {"track": track, "motion_model": walking_model.to_artefact(),
              "registration": Registration.static_camera(200, np.eye(3)).to_artefact()}
    on = InterpolateInitializer().run(inputs, InterpolateInitializer.Params(), Context("i"))["poses"]
    off = InterpolateInitializer().run(inputs, InterpolateInitializer.Params(cycles_from_stride=False),
                                       Context("i"))["poses"]
    # two cycles between detections: the phase wraps twice per gap with the hint, once without
    wraps = lambda p: int(np.sum(np.diff(p["phase"][5:62]) < -0.5))  # noqa: E731
    assert wraps(on) == 2 and wraps(off) == 1
