"""The walking refiner's heading-only state terms (``heading_sigma``, ``end_heading_sigma``): which
parameters they hold, how the detection windows' pull depends on the view, and that the chain choice
screens without them."""
import dataclasses

import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.appearance import part_histograms, quantise
from keypose_flow.refine.initialize import InitialMotion
from keypose_flow.refine.windows import RefineSettings, TrackData, _head_on, build_objective
from tests.refine.toy_scene import toy_scene


@pytest.fixture(scope="module")
def toy():
    model, frames, bgs, cams, truth, labels = toy_scene(n=20)
    q = quantise(frames[[0, -1]], 8, "hsv")
    hist, bh = part_histograms(q, labels[[0, -1]], 13, 8, "hsv")
    n = len(frames)
    init = InitialMotion(phase=truth["phase"], alpha=truth["alpha"], root_xy=truth["root_xy"],
                         heading=truth["heading"], valid=np.ones(n, bool), window=np.full(n, -1))
    data = TrackData(model=model, body=standard_body(), cameras=cams, frames=frames, hist=hist, space="hsv",
                     backgrounds=bgs, background_hist=bh, fps=25.0)
    return data, init


def _cameras_at(init, offset):
    """Cameras looking at the walker from ``offset`` (world metres, relative to the root)."""
    K = intrinsics(330.0, 320, 240)
    out = []
    for xy in init.root_xy:
        target = np.array([xy[0], xy[1], 0.9])
        R, t = look_at(target + np.asarray(offset, float), target)
        out.append(Camera(K, R, t, 320, 240))
    return out


def _state(obj, x):
    return obj.terms(x)["state"]


def test_the_heading_term_holds_the_end_headings_and_leaves_the_positions_free(toy):
    data, init = toy
    head_on = dataclasses.replace(data, cameras=_cameras_at(init, [6.0 * np.cos(0.3), 6.0 * np.sin(0.3), 1.2]))
    assert _head_on(head_on.cameras, init.root_xy, init.heading, (0, 19)) > 0.99   # walking away from it
    obj = build_objective(head_on, init, (0, 19), RefineSettings(heading_sigma=0.15))
    L = obj.param.layout
    x = obj.param.x0.copy()
    assert _state(obj, x) == 0.0
    y = x.copy()
    y[L.start_xy] += [0.3, -0.2]
    y[L.end_xy] += [0.4, 0.1]
    assert _state(obj, y) == 0.0                                 # root positions free
    y = x.copy()
    y[L.end_heading] += 0.15
    cos = _head_on(head_on.cameras, init.root_xy, init.heading, (0, 19))
    # w_s * 0.5 * n * (dθ / (σ / |cos|))^2 with w_s = 1, n = 20 frames, dθ = σ
    assert _state(obj, y) == pytest.approx(0.5 * 20 * cos ** 2)
    off = build_objective(head_on, init, (0, 19), RefineSettings())
    assert _state(off, y) == 0.0                                 # default: walking has no state term


def test_the_pull_weakens_as_the_view_turns_side_on(toy):
    data, init = toy                     # the toy scene's camera sees the walker nearly from the side
    side = _head_on(data.cameras, init.root_xy, init.heading, (0, 19))
    assert side < 0.3
    three_quarter = dataclasses.replace(data, cameras=_cameras_at(init, [-4.0, -4.0, 1.2]))
    oblique = _head_on(three_quarter.cameras, init.root_xy, init.heading, (0, 19))
    assert side < oblique < 0.99
    values = []
    for d in (data, three_quarter):
        obj = build_objective(d, init, (0, 19), RefineSettings(heading_sigma=0.15))
        y = obj.param.x0.copy()
        y[obj.param.layout.start_heading] += 0.2
        values.append(_state(obj, y))
    np.testing.assert_allclose(values, 0.5 * 20 * (0.2 / 0.15) ** 2 * np.array([side, oblique]) ** 2)
    square = dataclasses.replace(data, cameras=_cameras_at(init, [-6.0 * np.sin(0.34), 6.0 * np.cos(0.34), 1.2]))
    assert _head_on(square.cameras, init.root_xy, init.heading, (0, 19)) < 0.01   # square to the walk


def test_end_windows_pull_the_far_heading_by_their_own_sigma(toy):
    data, init = toy
    head_on = dataclasses.replace(data, cameras=_cameras_at(init, [6.0 * np.cos(0.3), 6.0 * np.sin(0.3), 1.2]))
    cos = _head_on(head_on.cameras, init.root_xy, init.heading, (5, 19))
    s = RefineSettings(heading_sigma=0.15, end_heading_sigma=0.35)
    obj = build_objective(head_on, init, (5, 19), s, end=True)
    y = obj.param.x0.copy()
    y[obj.param.layout.end_heading] += 0.35
    assert _state(obj, y) == pytest.approx(0.5 * 15 * cos ** 2)          # σ 0.35 / |cos|, 15 frames
    no_end = build_objective(head_on, init, (5, 19), RefineSettings(heading_sigma=0.15), end=True)
    assert _state(no_end, y) == 0.0
    side = build_objective(data, init, (5, 19), s, end=True)              # the toy camera: nearly side-on
    assert _state(side, y) < 0.3 * _state(obj, y)


def test_an_explicit_state_weight_keeps_the_full_state_term(toy):
    data, init = toy
    obj = build_objective(data, init, (0, 19), RefineSettings(state_weight=1.0, heading_sigma=0.15))
    y = obj.param.x0.copy()
    y[obj.param.layout.end_xy] += [0.1, 0.0]                  # σ 0.1 m: one standard deviation
    assert _state(obj, y) == pytest.approx(0.5 * 20)
