"""The linker decides between paths by evidence, not by how many detections a path can fit.

A walk seen from the side gives two chains of look-alike detections half a cycle apart: the key
posture (left leg in front) and its mirror (right leg in front). A reward per retained detection makes
whichever chain fits one more detection into the video win; charging every path for the key postures it
leaves unexplained lets the better-scoring chain win.
"""
import numpy as np
import pytest

from keypose_flow.camera import apply_homography
from keypose_flow.linking import ViterbiParams, ground_positions, link_viterbi, world_headings
from keypose_flow.linking.synthetic import score_track, synthetic_detections


def _mirror_set(seed: int, period: float = 30.0, mirror_ratio: float = 0.95):
    """True key postures plus a mirror chain half a cycle later that fits one more detection."""
    rng = np.random.default_rng(seed)
    ds = synthetic_detections("straight", n_frames=250, period=period, miss_fraction=0.0, fp_fraction=0.0,
                              rng=seed)
    h = ds.hypotheses
    true_rows = np.flatnonzero(np.asarray(ds.truth) >= 0)
    # the strongest row per true key posture (the set also holds a neighbouring-view hypothesis)
    _, first = np.unique(ds.truth[true_rows], return_index=True)
    rows = true_rows[first]
    # mirror chain: half a cycle before every true key posture, and one after the last if it fits
    mf = np.concatenate([h["frame"][rows] - period / 2, [h["frame"][rows][-1] + period / 2]])
    mf = np.rint(mf).astype(int)
    keep = (mf >= 2) & (mf <= 247)
    mf = mf[keep]
    src = np.concatenate([rows, rows[-1:]])[keep]
    mxy = ds.walker_xy[mf] + rng.normal(0, 0.05, (len(mf), 2))
    muv = apply_homography(ds.H_ground[mf], mxy[:, None, :])[:, 0]
    new = {k: np.asarray(v) for k, v in h.items() if np.ndim(v) > 0 and len(np.asarray(v)) == len(h["frame"])}
    out = {k: np.concatenate([v[rows], v[src]]) for k, v in new.items()}
    out["frame"] = np.concatenate([h["frame"][rows], mf])
    out["u"] = np.concatenate([h["u"][rows], muv[:, 0]])
    out["v"] = np.concatenate([h["v"][rows], muv[:, 1]])
    out["score"] = np.concatenate([h["score"][rows], h["score"][src] * mirror_ratio])
    out["n_frames"], out["key_names"] = h["n_frames"], h["key_names"]
    xy = ground_positions(out["frame"], np.stack([out["u"], out["v"]], 1), ds.H_ground)
    hd = world_headings(out["frame"], xy, out["view_angle"], ds.H_ground, ds.K)
    return ds, out, xy, hd, len(mf) - len(rows)


#: seeds whose mirror chain fits one more detection than the true one (the true chain starts late)
LONGER = [s for s in range(40) if _mirror_set(s)[4] > 0][:6]


@pytest.mark.parametrize("seed", LONGER + [1, 2])
def test_the_better_scoring_chain_wins_even_when_the_mirror_fits_one_more(seed):
    ds, h, xy, hd, extra = _mirror_set(seed)
    tr = link_viterbi(h, xy, hd, ds.fps)
    r = score_track(tr, ds.key_frames, ds.key_heading, ds.detected)
    assert r["precision"] == 1.0 and r["recall_detected"] == 1.0, (tr.frame, ds.key_frames)


def test_a_reward_per_detection_prefers_the_longer_mirror_chain():
    """The first version's objective (kept as the ablation) picks the mirror chain where it is longer."""
    assert len(LONGER) >= 4
    for seed in LONGER:
        ds, h, xy, hd, extra = _mirror_set(seed)
        tr = link_viterbi(h, xy, hd, ds.fps, ViterbiParams(reward_per="detection", score_reference="median",
                                                           miss_penalty=1.0, score_weight=1.0))
        assert score_track(tr, ds.key_frames, ds.key_heading, ds.detected)["precision"] < 0.5, seed


@pytest.mark.parametrize("cycle_frames", [25.0, 28.0, 30.0, 31.0])
def test_precision_holds_when_nc_is_off_by_a_few_frames(cycle_frames):
    """True period 28 frames; a prior Nc 3 frames off either way keeps precision ≥ 0.95 (the first
    version dropped to 0.33 on detector output when Nc moved by three frames)."""
    rows = []
    for seed in range(8):
        for kind in ("straight", "circle"):
            ds = synthetic_detections(kind, rng=50 + seed)
            h = ds.hypotheses
            xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
            hd = world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)
            tr = link_viterbi(h, xy, hd, ds.fps, ViterbiParams(cycle_frames=cycle_frames))
            rows.append(score_track(tr, ds.key_frames, ds.key_heading, ds.detected))
    assert np.mean([r["precision"] for r in rows]) >= 0.95
    assert np.mean([r["recall_detected"] for r in rows]) >= 0.9


def test_hypotheses_at_the_first_and_last_frame_are_ignored():
    ds = synthetic_detections("straight", rng=3)
    h = dict(ds.hypotheses)
    n = int(h["n_frames"])
    xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
    hd = world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)
    h["score"] = np.where(np.isin(h["frame"], [0, n - 1]), 10.0, h["score"])
    tr = link_viterbi(h, xy, hd, ds.fps)
    assert not np.isin(tr.frame, [0, n - 1]).any()


def test_bad_objective_options_raise():
    ds = synthetic_detections("straight", rng=0)
    h = ds.hypotheses
    xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
    hd = world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)
    for bad in (dict(reward_per="frame"), dict(score_reference="mean"), dict(score_quantile=1.5)):
        with pytest.raises(ValueError, match="link_viterbi"):
            link_viterbi(h, xy, hd, ds.fps, ViterbiParams(**bad))


def test_stage_reports_the_rival_chain_and_warns_on_a_near_tie():
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.linker.viterbi import ViterbiLinker

    ds, h, xy, hd, extra = _mirror_set(LONGER[0], mirror_ratio=1.0)   # the mirror as strong as the truth
    inputs = {**ds.stage_inputs(), "hypotheses": h}
    st = ViterbiLinker()
    ctx = Context("link")
    art = st.run(inputs, st.Params(ambiguity_margin=50.0), ctx)["track"]
    offs = np.min(np.abs(art["rival_frame"][:, None] - art["frame"][None, :]), axis=1)
    assert len(art["rival_frame"]) >= 6 and np.all(np.abs(offs - 15) <= 3)    # half a cycle away
    assert np.isfinite(art["rival_score_gap"])
    assert [d.code for d in ctx.diagnostics] == ["left_right_ambiguous"]
    quiet = Context("link")
    st.run(inputs, st.Params(ambiguity_margin=-1e9), quiet)
    assert quiet.diagnostics == []
