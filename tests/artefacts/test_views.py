"""Typed artefact views: real producer outputs round-trip; a wrong artefact names the field and the fix."""
import numpy as np
import pytest

from keypose_flow.artefacts import (ArtefactError, Hypotheses, Poses, Registration, Scene, Track)
from keypose_flow.engine.stage import Context
from keypose_flow.linking.synthetic import synthetic_detections
from keypose_flow.motion_model import load_shipped
from keypose_flow.registration import static_registration


@pytest.fixture(scope="module")
def linked():
    from keypose_flow_plugins.linker.viterbi import ViterbiLinker

    ds = synthetic_detections("circle", rng=1)
    inputs = ds.stage_inputs()
    track = ViterbiLinker().run(inputs, ViterbiLinker.Params(), Context("link"))["track"]
    return ds, inputs, track


def _same(a, b):
    assert set(a) == set(b)
    for k in a:
        if isinstance(a[k], dict):
            _same(a[k], b[k])
        else:
            assert np.array_equal(np.asarray(a[k]), np.asarray(b[k])), k


def test_producer_outputs_round_trip(linked):
    ds, inputs, track = linked
    for view, art in ((Hypotheses, inputs["hypotheses"]), (Registration, inputs["registration"]),
                      (Scene, inputs["scene"]), (Track, track),
                      (Registration, static_registration(4, np.eye(3)).to_artefact())):
        v = view.from_artefact(art)
        _same(v.to_artefact(), art)
    tv = Track.from_artefact(track)
    assert tv.rival_frame is not None and tv.frame.dtype == np.int64 and len(tv) == len(track["frame"])


def test_synthetic_scene_and_poses_views():
    from keypose_flow.refine.poses import poses_artefact
    from keypose_flow.scenes.synth import SynthConfig, synthesize

    scene = synthesize(SynthConfig(activity="walking", driver="model", n_frames=4, width=160, height=120,
                                   n_distractors=0, seed=1)).artefact()
    sv = Scene.from_artefact(scene)
    assert sv.n_frames == 4 and sv.groundtruth.markers.shape == (4, 15, 3)
    assert sv.frames is scene["frames"]                      # no copy of the frames
    _same(sv.to_artefact(), scene)
    model = load_shipped("walking")
    T, m = 5, model.n_components
    poses = poses_artefact(model, np.linspace(0, 1, T), np.zeros((T, m)), np.zeros((T, 2)), np.zeros(T),
                           np.ones(T, bool))
    pv = Poses.from_artefact(poses)
    assert pv.n_frames == T and pv.trace is None
    _same(pv.to_artefact(), poses)


def test_missing_field_names_artefact_field_and_producer(linked):
    _, inputs, _ = linked
    reg = dict(inputs["registration"])
    del reg["valid"]
    with pytest.raises(ArtefactError) as ei:
        Registration.from_artefact(reg, where="linker/viterbi: input 'registration'")
    e = ei.value
    assert e.artefact == "registration" and e.field == "valid"
    assert str(e).startswith("linker/viterbi: input 'registration': registration artefact, field 'valid': "
                             "missing (expected ndarray (T,) bool")
    assert "registration/static" in str(e)


def test_shapes_share_symbolic_dimensions_and_dtypes_are_checked(linked):
    _, inputs, _ = linked
    reg = dict(inputs["registration"], valid=np.ones(3, bool))
    with pytest.raises(ArtefactError, match=r"field 'valid': expected shape \(T,\) with T = \d+ "
                                            r"\(from 'H_ground'\), got \(3,\)"):
        Registration.from_artefact(reg)
    hyp = dict(inputs["hypotheses"], frame=inputs["hypotheses"]["frame"].astype(float))
    with pytest.raises(ArtefactError, match=r"hypotheses artefact, field 'frame': expected ndarray \(N,\) "
                                            r"int, got float"):
        Hypotheses.from_artefact(hyp)
    sc = dict(inputs["scene"], fps=-25.0)
    with pytest.raises(ArtefactError, match=r"scene artefact, field 'fps': must be > 0"):
        Scene.from_artefact(sc)
    with pytest.raises(ArtefactError, match="expected a mapping"):
        Scene.from_artefact([1, 2])


def test_conversion_to_canonical_dtypes_keeps_values_and_extras():
    H = np.tile(np.eye(3, dtype=np.float32), (2, 1, 1))
    art = {"H_ground": H, "H_pair": H, "inliers": np.array([3, 4], np.int32), "valid": np.array([1, 0]) > 0,
           "static": np.bool_(True), "mine": "kept"}
    v = Registration.from_artefact(art)
    assert v.H_ground.dtype == np.float64 and v.inliers.dtype == np.int64 and v.static is True
    assert v.extras == {"mine": "kept"} and v.to_artefact()["mine"] == "kept"
    assert np.array_equal(v.H_ground, H)


def test_groundtruth_errors_name_the_nested_field(linked):
    _, inputs, _ = linked
    sc = dict(inputs["scene"], groundtruth={"markers": np.zeros((7, 15, 3))})
    with pytest.raises(ArtefactError, match=r"scene artefact, field 'groundtruth.markers': expected shape "
                                            r"\(T, 15, 3\) with T = \d+ \(from 'frames'\)"):
        Scene.from_artefact(sc)


def test_motion_model_and_templates_follow_the_protocol():
    from keypose_flow.detect.templates import TemplateBank
    from keypose_flow.motion_model import MotionModel

    with pytest.raises(ArtefactError, match="motion_model artefact, field 'activity': missing.*motion_model/pca"):
        MotionModel.from_artefact({}, where="x")
    with pytest.raises(ArtefactError, match="templates artefact, field 'point_start'.*templates/spatiotemporal"):
        TemplateBank.from_artefact({"n_bins": 8})
