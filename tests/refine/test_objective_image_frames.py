"""The objective's image terms on a subset of a window's frames (``image_every``)."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.refine.edges import EdgeMaps, EdgeSettings
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import Objective, image_frames
from keypose_flow.refine.parametrisation import WalkingParametrisation
from tests.refine.test_objective_population import toy  # noqa: F401  (the 16-frame toy scene's fixture)
from tests.refine.test_refiner_chains import mirrored  # noqa: F401  (the walking scene with the wrong chain)


def test_image_frames_take_every_kth_frame_and_the_last():
    np.testing.assert_array_equal(image_frames(8, 1), np.arange(8))
    np.testing.assert_array_equal(image_frames(8, 2), [0, 2, 4, 6, 7])
    np.testing.assert_array_equal(image_frames(9, 2), [0, 2, 4, 6, 8])
    np.testing.assert_array_equal(image_frames(10, 3), [0, 3, 6, 9])
    np.testing.assert_array_equal(image_frames(1, 4), [0])
    np.testing.assert_array_equal(image_frames(3, 5), [0, 2])


@pytest.mark.parametrize("every, n", [(0, 8), (-1, 8), (1.5, 8), (2, 0)])
def test_image_frames_reject_bad_arguments(every, n):
    with pytest.raises(ValueError, match="image_frames"):
        image_frames(n, every)


def objective(toy, every, edge_weight=3.0, feet=None):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, stride=2)
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"])
    edges = EdgeMaps(frames, 2, EdgeSettings(), bgs) if edge_weight > 0 else None
    return Objective(model, standard_body(), par, cams, L, lam=2.0, edges=edges, edge_weight=edge_weight,
                     feet=feet, image_every=every)


def points(obj, n=6, seed=1):
    rng = np.random.default_rng(seed)
    return obj.param.x0 + rng.normal(size=(n, obj.param.size)) * 0.5 * obj.param.scale(obj.model.eigenvalues)


def test_every_frame_is_the_default_objective_bit_for_bit(toy):
    model, frames, bgs, cams, truth, hist, bh = toy
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bgs, stride=2)
    par = WalkingParametrisation(truth["phase"], truth["alpha"], truth["root_xy"], truth["heading"])
    default = Objective(model, standard_body(), par, cams, L, lam=2.0,
                        edges=EdgeMaps(frames, 2, EdgeSettings(), bgs), edge_weight=3.0)
    one = objective(toy, 1)
    X = points(one)
    np.testing.assert_array_equal(one.values(X), default.values(X))
    np.testing.assert_array_equal(one.image_frames, np.arange(one.param.n))


def test_the_image_terms_are_the_scaled_sums_over_the_picked_frames(toy):
    seen = []

    def feet(joints):                                         # a foot term on every frame of the window
        seen.append(len(joints))
        return float((joints[:, 0, 2] ** 2).sum())

    full, half = objective(toy, 1, feet=feet), objective(toy, 2, feet=feet)
    n = full.param.n
    sub = image_frames(n, 2)
    np.testing.assert_array_equal(half.image_frames, sub)
    X = points(full)
    tf, th = full.terms_many(X), half.terms_many(X)
    for k in ("prior", "heading", "state", "feet"):           # the image-free terms: every frame, unchanged
        np.testing.assert_array_equal(th[k], tf[k])
    assert set(seen) == {n} and np.all(th["feet"] > 0)
    assert np.any(th["likelihood"] != tf["likelihood"]) and np.any(th["edge"] != tf["edge"])
    for i, x in enumerate(X):
        J = full.joints(x)
        gains, cost = full.image(J[sub], sub)
        assert th["likelihood"][i] == pytest.approx(-gains.sum() * n / len(sub) / full.body_pixels, rel=1e-12)
        assert th["edge"][i] == pytest.approx(3.0 * cost.sum() * n / len(sub), rel=1e-12)
    np.testing.assert_allclose(half.values(X), [half(x) for x in X], atol=1e-9, rtol=0)   # population = loop
    assert half.body_pixels == full.body_pixels                # the scale: every frame at the initialisation


def test_a_subset_still_prefers_the_truth(toy):
    obj = objective(toy, 2, edge_weight=3.0)
    x = obj.param.x0
    shifted = x.copy()
    shifted[obj.param.layout.start_xy] += [0.15, 0.0]
    shifted[obj.param.layout.end_xy] += [0.15, 0.0]
    t = obj.terms_many(np.stack([x, shifted]))
    assert t["likelihood"][0] < t["likelihood"][1] and t["edge"][0] < t["edge"][1]


def test_a_bad_image_every_names_the_parameter(toy):
    with pytest.raises(ValueError, match="image_frames: every must be an integer >= 1"):
        objective(toy, 0)


def test_the_refine_setting_reaches_the_window_objective(toy):
    from keypose_flow.body import standard_body as body
    from keypose_flow.refine.initialize import InitialMotion
    from keypose_flow.refine.windows import RefineSettings, TrackData, build_objective
    model, frames, bgs, cams, truth, hist, bh = toy
    n = len(frames)
    init = InitialMotion(phase=truth["phase"], alpha=truth["alpha"], root_xy=truth["root_xy"],
                         heading=truth["heading"], valid=np.ones(n, bool), window=np.full(n, -1))
    data = TrackData(model=model, body=body(), cameras=cams, frames=frames, hist=hist, space="hsv",
                     backgrounds=bgs, background_hist=bh, fps=25.0)
    assert RefineSettings().image_every == 1
    every = build_objective(data, init, (2, 13), RefineSettings())
    third = build_objective(data, init, (2, 13), RefineSettings(image_every=3))
    np.testing.assert_array_equal(every.image_frames, np.arange(12))
    np.testing.assert_array_equal(third.image_frames, [0, 3, 6, 9, 11])
    x = third.param.x0
    assert third.terms(x)["prior"] == every.terms(x)["prior"]
    assert third.terms(x)["likelihood"] != every.terms(x)["likelihood"]


@pytest.mark.slow  # the walking scene and two refinements with its chain choice: 20-40 s
def test_image_every_speeds_the_final_refinement_and_leaves_the_chain_choice(mirrored):
    # the chain screenings keep every frame (their margins are calibrated so): the chain evidence, margin
    # and choice are today's bit for bit; the kept chain's refinement scores every other frame
    from tests.refine.test_refiner_chains import _refine
    inputs, _ = mirrored
    # the screenings spend the whole budget (80 per window): past Nelder-Mead's first simplex, where k shows
    every, _ = _refine(inputs, image_every=1, screen_budget=1.0)
    half, _ = _refine(inputs, image_every=2, screen_budget=1.0)
    for k in ("chain", "chain_margin", "chain_evidence", "chain_likelihood", "chain_edge", "chain_screen_evals"):
        np.testing.assert_array_equal(np.asarray(half[k]), np.asarray(every[k]), err_msg=k)
    assert int(half["n_evals"]) == int(every["n_evals"])
    assert not np.array_equal(np.asarray(half["alpha"]), np.asarray(every["alpha"]))
    assert np.nanmax(np.abs(np.asarray(half["joints"]) - np.asarray(every["joints"]))) < 0.3     # metres
