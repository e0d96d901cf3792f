import numpy as np
import pytest

from keypose_flow.refine import refine
from keypose_flow.refine.particle import beta_for_survival, systematic_resample

TARGET = np.array([0.7, -0.4, 0.3, 0.5])
W = np.array([1.0, 4.0, 0.5, 2.0])


def quad(x):
    return float((W * (x - TARGET) ** 2).sum()) + 3.0


@pytest.mark.parametrize("method,opts,tol", [
    ("nelder_mead", {}, 1e-3),
    ("particle", {}, 0.1),
])
def test_finds_shifted_quadratic_minimum(method, opts, tol):
    r = refine(quad, np.zeros(4), method=method, scale=0.5, seed=3, **opts)
    assert r.success
    np.testing.assert_allclose(r.x, TARGET, atol=tol)
    assert r.fun == pytest.approx(quad(r.x))
    assert r.nfev == len(r.trace) > 10
    assert r.trace[0] == pytest.approx(quad(np.zeros(4)))      # the initialisation is evaluated first
    assert r.fun == pytest.approx(r.trace.min())
    assert r.fun < r.trace[0]


@pytest.mark.parametrize("method", ["particle", "nelder_mead"])
def test_deterministic(method):
    a = refine(quad, np.zeros(4), method=method, seed=7)
    b = refine(quad, np.zeros(4), method=method, seed=7)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.trace, b.trace)
    if method == "particle":
        c = refine(quad, np.zeros(4), method=method, seed=8)
        assert not np.array_equal(a.trace, c.trace)


def test_particle_parallel_matches_serial():
    a = refine(quad, np.zeros(4), method="particle", seed=1, n_particles=10, n_layers=2)
    b = refine(quad, np.zeros(4), method="particle", seed=1, n_particles=10, n_layers=2, n_jobs=2)
    np.testing.assert_allclose(a.trace, b.trace)


def test_failure_is_a_value():
    r = refine(lambda x: np.nan, np.zeros(2), method="particle", n_particles=4, n_layers=2)
    assert not r.success and r.nfev == 8
    assert not r


def test_misuse_raises():
    with pytest.raises(ValueError, match="known methods"):
        refine(quad, np.zeros(4), method="bfgs")
    with pytest.raises(TypeError, match="unknown options"):
        refine(quad, np.zeros(4), method="nelder_mead", n_particles=3)
    with pytest.raises(ValueError, match="scale"):
        refine(quad, np.zeros(4), scale=-1.0)


def test_beta_and_resampling():
    f = np.array([0.0, 1.0, 2.0, 10.0, np.inf])
    beta = beta_for_survival(f, 0.5)
    w = np.exp(-beta * f)
    ess = w.sum() ** 2 / (len(f) * (w ** 2).sum())
    assert ess == pytest.approx(0.5, abs=0.02)
    idx = systematic_resample(np.array([0.0, 1.0, 0.0, 3.0]), np.random.default_rng(0))
    assert set(idx) <= {1, 3} and (idx == 3).sum() == 3


def test_status_says_why_the_optimiser_stopped():
    from keypose_flow.refine.result import BUDGET_EXHAUSTED, CONVERGED, NONFINITE
    short = refine(quad, np.zeros(4), method="nelder_mead", scale=0.5, maxfev=20)
    assert short.status == BUDGET_EXHAUSTED and short.budget_exhausted and not short.success
    assert short.nfev >= 20 == short.budget and short.nit > 0 and short.method == "nelder_mead"
    done = refine(quad, np.zeros(4), method="nelder_mead", scale=0.5, maxfev=5000, xatol=1e-6, fatol=1e-9)
    assert done.status == CONVERGED and done.success and done.nfev < 5000
    pf = refine(quad, np.zeros(4), method="particle", n_particles=5, n_layers=3)
    assert pf.status == CONVERGED and pf.nit == 3 and pf.nfev == pf.budget == 15
    bad = refine(lambda x: np.inf, np.zeros(2), method="nelder_mead", maxfev=30)
    assert bad.status == NONFINITE and not bad.success


def test_options_object_sets_the_method():
    from keypose_flow.refine.nelder_mead import NelderMeadOptions
    a = refine(quad, np.zeros(4), scale=0.5, options=NelderMeadOptions(maxfev=40))
    b = refine(quad, np.zeros(4), method="nelder_mead", scale=0.5, maxfev=40)
    assert a.method == "nelder_mead" and np.array_equal(a.trace, b.trace)
    with pytest.raises(ValueError, match="options of 'nelder_mead'"):
        refine(quad, np.zeros(4), method="particle", options=NelderMeadOptions())
    with pytest.raises(TypeError, match="not both"):
        refine(quad, np.zeros(4), options=NelderMeadOptions(), maxfev=3)
