"""The Nelder-Mead port: scipy's iteration step for step, populations evaluated in one call."""
import warnings

import numpy as np
import pytest
from scipy.optimize import minimize

from keypose_flow.refine.nelder_mead import NelderMeadOptions, nelder_mead
from keypose_flow.refine.particle import ParticleOptions, annealed_particles
from keypose_flow.refine.result import CountingObjective


def rosen(x):
    x = np.asarray(x, float)
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


class Population:
    """An objective with a population evaluation that records the size of every call."""

    def __init__(self, f):
        self.f, self.calls = f, []

    def __call__(self, x):
        self.calls.append(1)
        return self.f(x)

    def values(self, X):
        self.calls.append(len(X))
        return np.array([self.f(x) for x in X])


def scipy_trace(f, x0, scale, maxfev, xatol, fatol):
    counted = CountingObjective(f)
    sim = np.vstack([x0, x0 + np.diag(scale)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = minimize(counted, x0, method="Nelder-Mead",
                       options=dict(maxfev=maxfev, xatol=xatol, fatol=fatol, initial_simplex=sim,
                                    adaptive=len(x0) > 6))
    return counted.trace, res


@pytest.mark.parametrize("d, maxfev", [(3, 400), (3, 37), (9, 300), (9, 23), (9, 10), (4, 5)])
def test_the_port_takes_scipys_steps(d, maxfev):
    rng = np.random.default_rng(d)
    x0 = rng.normal(size=d)
    scale = rng.uniform(0.05, 0.5, size=d)
    ref, res_sp = scipy_trace(rosen, x0, scale, maxfev, 1e-6, 1e-8)
    pop = Population(rosen)
    res = nelder_mead(pop, x0, scale, NelderMeadOptions(maxfev=maxfev, xatol=1e-6, fatol=1e-8))
    np.testing.assert_array_equal(res.trace, ref)
    assert res.nfev == res_sp.nfev and res.nit == res_sp.nit
    assert res.budget_exhausted == (res_sp.status == 1)
    assert res.fun == ref.min()
    assert sum(pop.calls) == res.nfev
    assert pop.calls[0] == min(d + 1, maxfev)            # the initial simplex in one call


def steps(x):
    """A staircase: contractions fail on its flats, so the simplex shrinks."""
    return float(np.floor(4 * np.abs(np.asarray(x, float))).sum())


@pytest.mark.parametrize("maxfev", [200, 31, 33])
def test_shrink_steps_are_one_call_and_scipys(maxfev):
    x0, scale = np.full(3, 0.7), np.full(3, 0.3)
    ref, res_sp = scipy_trace(steps, x0, scale, maxfev, 1e-8, 1e-10)
    pop = Population(steps)
    res = nelder_mead(pop, x0, scale, NelderMeadOptions(maxfev=maxfev, xatol=1e-8, fatol=1e-10))
    np.testing.assert_array_equal(res.trace, ref)
    assert res.nit == res_sp.nit
    assert pop.calls.count(3) >= 2                       # shrink steps of d = 3 points, one call each


def test_the_port_without_a_population_method_is_the_same():
    x0, scale = np.array([-1.2, 1.0, 0.5]), np.array([0.3, 0.3, 0.3])
    ref, _ = scipy_trace(rosen, x0, scale, 200, 1e-4, 1e-6)
    res = nelder_mead(rosen, x0, scale, NelderMeadOptions(maxfev=200, xatol=1e-4, fatol=1e-6))
    np.testing.assert_array_equal(res.trace, ref)


def test_nonfinite_values_count_as_infinite():
    f = lambda x: np.nan if x[0] > 0.5 else float(((x - 0.2) ** 2).sum())  # noqa: E731
    res = nelder_mead(Population(f), np.zeros(2), np.ones(2), NelderMeadOptions(maxfev=100))
    assert np.isinf(res.trace).any() and res.fun < 1e-3


def test_particles_evaluate_each_layer_in_one_call():
    pop = Population(rosen)
    opts = ParticleOptions(n_particles=12, n_layers=4)
    res = annealed_particles(pop, np.zeros(3), np.full(3, 0.3), opts, seed=1)
    assert pop.calls == [12] * 4
    ref = annealed_particles(rosen, np.zeros(3), np.full(3, 0.3), opts, seed=1)
    np.testing.assert_array_equal(res.trace, ref.trace)
    np.testing.assert_array_equal(res.x, ref.x)
