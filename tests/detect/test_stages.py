"""The detector stages on toy inputs: the hypotheses contract, weights switch, key selection."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.artefacts import Scene
from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context
from keypose_flow_plugins.detector.chamfer import ChamferDetector

from .detect_shapes import clutter_frame, paste, stick_figure, toy_bank

FIELDS = {"frame", "u", "v", "scale", "height_px", "view", "view_angle", "key", "score",
          "distance", "alpha", "template", "n_frames", "key_names"}


@pytest.fixture(scope="module")
def toy_scene():
    rng = np.random.default_rng(2)
    bg = clutter_frame(rng, n_lines=10)
    frames = []
    for sp in (0.06, 0.15, 0.24, 0.15, 0.06):
        f = bg.copy()
        m, a = stick_figure(80, sp)
        paste(f, m, a, (120, 200))
        frames.append(f)
    return Scene.of_frames(np.stack(frames), fps=25.0).to_artefact()


def test_bank_artefact_round_trip():
    bank = toy_bank()
    back = TemplateBank.from_artefact(bank.to_artefact())
    np.testing.assert_array_equal(back.points.dx, bank.points.dx)
    np.testing.assert_array_equal(back.points.weight, bank.points.weight)
    assert back.key_names == bank.key_names and len(back) == len(bank)
    with pytest.raises(ValueError, match="templates/spatiotemporal"):
        TemplateBank.from_artefact({"frames": np.zeros(1)})


def test_chamfer_stage_returns_the_hypotheses_contract(toy_scene):
    bank = toy_bank(heights=(70, 80, 90), spreads=(0.06, 0.15, 0.24))
    st = ChamferDetector()
    out = st.run({"scene": toy_scene, "templates": bank.to_artefact()},
                 st.Params(temporal_window=1), Context("det"))["hypotheses"]
    assert FIELDS <= set(out)
    n = len(out["frame"])
    assert n > 0 and out["alpha"].shape == (n, 2) and out["n_frames"] == 5
    best = np.argmax(out["score"])
    assert out["frame"][best] == 1 and abs(out["u"][best] - 120) <= 1
    assert abs(out["v"][best] - 200) <= 1 and out["height_px"][best] == 80
    norm = np.sqrt(70.0 / out["height_px"])
    np.testing.assert_allclose(out["score"], 1.0 / np.maximum(out["distance"] * norm, 0.5))


def test_resize_reports_original_pixels(toy_scene):
    import cv2
    big = Scene.of_frames(np.stack([cv2.resize(f, None, fx=2, fy=2) for f in toy_scene["frames"]])
                          ).to_artefact()
    bank = toy_bank(heights=(70, 80, 90), spreads=(0.06, 0.15, 0.24))
    st = ChamferDetector()
    out = st.run({"scene": big, "templates": bank.to_artefact()},
                 st.Params(resize=0.5, temporal_window=1), Context("det"))["hypotheses"]
    best = np.argmax(out["score"])
    assert abs(out["u"][best] - 240.5) <= 2.5 and abs(out["v"][best] - 400.5) <= 2.5
    assert out["height_px"][best] == 160


def test_unknown_key_names_the_fix(toy_scene):
    st = ChamferDetector()
    with pytest.raises(ValueError, match="the bank has"):
        st.run({"scene": toy_scene, "templates": toy_bank().to_artefact()},
               st.Params(keys=["nope"]), Context("det"))


def test_key_heading_offsets_are_the_circular_mean_posture_heading():
    """frame heading = hip-line heading − offset[key]; offsets average the bank's posture headings."""
    import dataclasses
    bank = toy_bank()
    K = len(bank.key_names)
    ph = np.full(len(bank), np.nan)
    for k in range(K):
        idx = np.flatnonzero(np.asarray(bank.key) == k)
        # headings straddling ±π must average to π, not 0
        if k == 0:
            vals = np.where(np.arange(len(idx)) % 2 == 0, np.pi - 0.1, -np.pi + 0.1)
            if len(idx) % 2:
                vals[-1] = np.pi
            ph[idx] = vals
        else:
            ph[idx] = 0.3
    off = dataclasses.replace(bank, posture_heading=ph).key_heading_offsets()
    assert off.shape == (K,)
    assert abs(abs(off[0]) - np.pi) < 1e-9
    if K > 1:
        np.testing.assert_allclose(off[1:], 0.3)
