"""The linker stages on a synthetic detection set: artefact contract of docs/ARCHITECTURE.md."""
import numpy as np

from keypose_flow.engine.stage import Context
from keypose_flow.linking.synthetic import synthetic_detections
from keypose_flow_plugins.linker.greedy import GreedyLinker
from keypose_flow_plugins.linker.viterbi import ViterbiLinker

TRACK_KEYS = {"frame", "ground_xy", "heading", "alpha", "key", "hypothesis", "rejected", "traj_frame",
              "traj_xy", "traj_heading"}


def _inputs(ds):
    return ds.stage_inputs()


def test_viterbi_and_greedy_stages_contract():
    ds = synthetic_detections("circle", rng=3)
    for S in (ViterbiLinker, GreedyLinker):
        st = S()
        art = st.run(_inputs(ds), st.Params(), Context("link"))["track"]
        assert TRACK_KEYS <= set(art)
        K = len(art["frame"])
        assert art["ground_xy"].shape == (K, 2) and art["heading"].shape == (K,)
        assert art["rejected"].shape == (len(ds.hypotheses["frame"]),)
        assert art["traj_xy"].shape == (len(art["traj_frame"]), 2)


def test_viterbi_stage_degrees_at_the_edge():
    ds = synthetic_detections("straight", rng=3)
    st = ViterbiLinker()
    a = st.run(_inputs(ds), st.Params(), Context("link"))["track"]
    b = st.run(_inputs(ds), st.Params(heading_offsets_deg=[0.0], heading_offset_logp=[0.0]), Context("link"))["track"]
    assert len(a["frame"]) >= 2 and len(b["frame"]) >= 2
