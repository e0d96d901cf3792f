"""The candidate chains in the poses artefact are declared fields of the Poses view (#15: candidates,
chain*, runner_up were undeclared extras), older artefacts load, and the consumers of refined poses (contact
sheet, trajectory, evaluation) show the chain the refiner chose, not the linker's kept one."""
import numpy as np
import pytest

from keypose_flow.artefacts import ArtefactError, Poses
from keypose_flow.artefacts.poses import ChainCandidates, ChainKeys, ChainPoses, chain_track
from keypose_flow.engine.h5store import read_artefact, write_artefact
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.chains import ChainCandidate, chain_key_postures
from keypose_flow.refine.poses import poses_artefact

T = 40


def _poses(model, shift=0.0):
    m = model.n_components
    return poses_artefact(model, np.linspace(0, 1.3, T) + shift, np.zeros((T, m)), np.c_[np.linspace(0, 2, T),
                          np.zeros(T)], np.zeros(T), np.ones(T, bool))


def _refined(model):
    """Refined poses as a refiner with candidate chains writes them (mirror chosen, kept the runner-up)."""
    p = _poses(model)
    ru = _poses(model, 0.5)
    ru.update(chain="kept", chain_frame=np.array([5, 30]))
    p.update(chain="mirror", chain_frame=np.array([5, 30]), chain_names=np.array(["kept", "mirror", "shifted"]),
             chain_evidence=np.array([-1.0, -1.4, np.nan]), chain_margin=0.4, chain_span=np.array([5, 30]),
             chain_phase_offset=np.array([0.5, 0.0, np.nan]), chain_screen_evals=300, chain_ambiguous=True,
             chain_keys={"frame": np.array([20, 36]), "ground_xy": np.array([[1.0, 0.0], [1.8, 0.1]]),
                         "heading": np.array([0.1, 0.2]), "key": np.array([0, 0])},
             runner_up=ru, runner_up_chain="kept")
    cand = _poses(model, 0.5)
    cand.update(chain_frame=np.array([5, 30]), chain_key_phase=np.array([0.5, 0.5]),
                chain_ground_xy=np.zeros((2, 2)), chain_heading=np.zeros(2), chain_key=np.zeros(2, np.int64))
    p["candidates"] = {"mirror": cand}
    return p


def test_chain_fields_are_declared_and_round_trip_through_the_cache(tmp_path):
    model = load_shipped("walking")
    art = _refined(model)
    v = Poses.from_artefact(art)
    # nothing of the chains rides in extras any more
    assert not set(v.extras) & {"candidates", "chain", "chain_frame", "chain_keys", "chain_names", "chain_evidence",
                                "chain_margin", "chain_span", "chain_phase_offset", "chain_screen_evals",
                                "chain_ambiguous", "runner_up", "runner_up_chain"}
    assert isinstance(v.candidates, ChainCandidates) and isinstance(v.candidates.mirror, ChainPoses)
    assert v.candidates.shifted is None and v.candidates.mirror.chain_key.dtype == np.int64
    assert isinstance(v.runner_up, ChainPoses) and v.runner_up.chain == "kept"
    assert isinstance(v.chain_keys, ChainKeys) and v.chain == "mirror" and v.chain_ambiguous is True
    assert v.chain_margin == pytest.approx(0.4)
    write_artefact(str(tmp_path / "poses.h5"), v.to_artefact(), {})
    back = Poses.from_artefact(read_artefact(str(tmp_path / "poses.h5")))
    np.testing.assert_array_equal(back.chain_keys.frame, [20, 36])
    np.testing.assert_array_equal(back.candidates.mirror.chain_frame, [5, 30])
    np.testing.assert_allclose(back.runner_up.phase, v.runner_up.phase)
    assert [str(n) for n in back.chain_names] == ["kept", "mirror", "shifted"] and back.chain_ambiguous is True


def test_older_poses_artefacts_load_and_wrong_chain_fields_name_the_field():
    model = load_shipped("walking")
    old = _poses(model)                       # an artefact written before the chain fields existed
    v = Poses.from_artefact(old)
    assert v.candidates is None and v.chain is None and v.runner_up is None and v.chain_keys is None
    # an older refiner's artefact: chain fields without chain_keys / chain_ambiguous
    art = _refined(model)
    del art["chain_keys"], art["chain_ambiguous"]
    assert Poses.from_artefact(art).chain == "mirror"
    bad = _refined(model)
    bad["candidates"]["mirror"]["phase"] = np.zeros(T + 1)       # another number of frames than the poses
    with pytest.raises(ArtefactError, match="candidates"):
        Poses.from_artefact(bad)
    bad = _refined(model)
    bad["chain_keys"]["heading"] = np.zeros(3)
    with pytest.raises(ArtefactError, match="chain_keys"):
        Poses.from_artefact(bad)


def test_chain_track_is_the_chosen_chain():
    model = load_shipped("walking")
    track = {"frame": np.array([5, 30]), "ground_xy": np.zeros((2, 2)), "heading": np.zeros(2), "key": np.zeros(2, int),
             "hypothesis": np.array([3, 9]), "score": 1.0}
    art = _refined(model)
    ct = chain_track(art, track)
    np.testing.assert_array_equal(ct["frame"], [20, 36])
    np.testing.assert_allclose(ct["ground_xy"], [[1.0, 0.0], [1.8, 0.1]])
    assert "hypothesis" not in ct and ct["score"] == 1.0
    assert chain_track(Poses.from_artefact(art), track)["frame"].tolist() == [20, 36]   # the view too
    art["chain"] = "kept"
    assert chain_track(art, track) is track               # the linker's chain: its own track
    assert chain_track(_poses(model), track) is track     # no candidate chains
    assert chain_track(_refined(model), None) is None     # no track connected


def test_chain_key_postures_of_a_mirror_chain_are_half_a_cycle_from_its_detections():
    # the refined phase goes 0.5 -> 2.5 over 61 frames (30 frames a cycle): the key posture (phase 0) falls
    # on frames 15 and 45; the mirror chain's detections at 0 and 30 show the posture half a cycle away
    Tn = 61
    phase = 0.5 + np.arange(Tn) / 30.0
    root = np.c_[np.arange(Tn) * 0.04, np.zeros(Tn), np.ones(Tn)]
    hip = np.full(Tn, 0.3)
    valid = np.ones(Tn, bool)
    mirror = ChainCandidate("mirror", np.array([0, 30]), np.array([0.5, 0.5]), None,
                            ground_xy=np.zeros((2, 2)), heading=np.zeros(2), key=np.zeros(2, np.int64))
    k = chain_key_postures(mirror, np.array([0.0]), phase, root, hip, valid)
    np.testing.assert_array_equal(k["frame"], [15, 45])
    np.testing.assert_allclose(k["ground_xy"], root[[15, 45], :2])
    np.testing.assert_allclose(k["heading"], 0.3)
    # a detection near the end looks back: the last one at 58 has no key posture after it
    late = ChainCandidate("mirror", np.array([30, 58]), np.array([0.5, 0.5]), None)
    np.testing.assert_array_equal(chain_key_postures(late, np.array([0.0]), phase, root, hip, valid)["frame"],
                                  [45])                 # 58 -> 45 (looking back), the same as 30's: kept once
    # the kept chain's (and the rival's) key postures are its detections
    kept = ChainCandidate("kept", np.array([15, 45]), np.array([0.0, 0.0]), None,
                          ground_xy=np.ones((2, 2)), heading=np.full(2, 0.2), key=np.zeros(2, np.int64))
    k = chain_key_postures(kept, np.array([0.0]), phase, root, hip, valid)
    np.testing.assert_array_equal(k["frame"], [15, 45])
    np.testing.assert_allclose(k["ground_xy"], 1.0) and np.testing.assert_allclose(k["heading"], 0.2)
