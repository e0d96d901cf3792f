"""Diagnostics of the initializer and the refiners: raised when meaningful, once per stage run."""
import numpy as np
import pytest

from keypose_flow.engine.stage import Context
from keypose_flow.refine.optimize import RefineResult
from keypose_flow.refine.windows import FixedParameters, TrackRefinement
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
from keypose_flow_plugins.refiner._common import refinement_diagnostics


@pytest.fixture(scope="module")
def walking_model():
    from keypose_flow.motion_model import load_shipped
    return load_shipped("walking")


def run_init(model, frames, T=200):
    frames = np.asarray(frames)
    K = len(frames)
    track = {"frame": frames, "ground_xy": np.stack([frames * 0.05, np.zeros(K)], -1),
             "heading": np.zeros(K), "alpha": np.zeros((K, model.m if hasattr(model, "m") else
                                                        len(model.eigenvalues))),
             "key": np.zeros(K, int)}
    ctx = Context("init")
    InterpolateInitializer().run({"track": track, "motion_model": model.to_artefact(),
                                  "registration": {"H_ground": np.tile(np.eye(3), (T, 1, 1))}},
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


def fake_refinement(traces, n_evals, alphas):
    res = [RefineResult(x=np.zeros(1), fun=float(np.min(t)), success=True, message="", n_evals=n,
                        trace=np.asarray(t, float)) for t, n in zip(traces, n_evals)]
    T = 10 * len(traces) + 1
    alpha = np.repeat(np.asarray(alphas, float), 10, axis=0)
    alpha = np.concatenate([alpha, alpha[-1:]])
    return TrackRefinement(phase=np.zeros(T), alpha=alpha, root_xy=np.zeros((T, 2)), heading=np.zeros(T),
                           trace=np.concatenate(traces), n_evals=sum(n_evals), results=res,
                           windows=[(10 * k, 10 * k + 10) for k in range(len(traces))])


class Model:
    eigenvalues = np.array([1.0, 1.0])


def test_refiner_diagnostics_are_aggregated():
    flat_cap = np.r_[100.0, np.linspace(90, 50, 200), np.full(99, 50.0)]    # at the cap, converged
    improving = np.r_[100.0, np.linspace(99, 20, 299)]                     # at the cap, still going
    near = np.r_[100.0, np.full(299, 99.9)]                                # barely moved
    res = fake_refinement([flat_cap, improving, improving, near], [300] * 4,
                          [[0, 0], [0, 0], [0, 0], [5.0, 0]])
    ctx = Context("r")
    s = refinement_diagnostics(ctx, res, res.windows, Model(), lambda k: np.zeros(2), "nelder_mead",
                               300, 0.01)
    by = {d.code: d for d in ctx.diagnostics}
    assert sorted(by) == ["refine_budget_exhausted", "refine_near_start", "refine_on_bound"]
    assert len(ctx.diagnostics) == 3                                      # one per kind, not per window
    assert by["refine_budget_exhausted"].details["windows"] == ["10..20", "20..30"]
    assert by["refine_near_start"].details["windows"] == ["30..40"]
    assert by["refine_on_bound"].details["windows"] == ["30..40"]
    assert s["at_cap"].all()
    # a converged run at the cap is not worth a warning; the particle refiner has no cap
    ctx = Context("r")
    refinement_diagnostics(ctx, fake_refinement([flat_cap], [300], [[0, 0]]), [(0, 10)], Model(),
                           lambda k: np.zeros(2), "nelder_mead", 300, 0.01)
    assert ctx.diagnostics == []
    ctx = Context("r")
    refinement_diagnostics(ctx, fake_refinement([improving], [300], [[0, 0]]), [(0, 10)], Model(),
                           lambda k: np.zeros(2), "particle", None, 0.01)
    assert ctx.diagnostics == []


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
    track = {"frame": frames, "ground_xy": np.stack([frames * 0.05, np.zeros(K)], -1), "heading": np.zeros(K),
             "alpha": np.zeros((K, len(walking_model.eigenvalues))), "key": np.zeros(K, int)}
    inputs = {"track": track, "motion_model": walking_model.to_artefact(),
              "registration": {"H_ground": np.tile(np.eye(3), (200, 1, 1))}}
    on = InterpolateInitializer().run(inputs, InterpolateInitializer.Params(), Context("i"))["poses"]
    off = InterpolateInitializer().run(inputs, InterpolateInitializer.Params(cycles_from_stride=False),
                                       Context("i"))["poses"]
    # two cycles between detections: the phase wraps twice per gap with the hint, once without
    wraps = lambda p: int(np.sum(np.diff(p["phase"][5:62]) < -0.5))  # noqa: E731
    assert wraps(on) == 2 and wraps(off) == 1
