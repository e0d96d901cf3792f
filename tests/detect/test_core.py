"""Edges, distance transforms, contours, chamfer matching and NMS on shapes with a known answer."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from keypose_flow.detect.chamfer import (_coarse_distance_sliced, _local_minima, coarse_distance,
                                         coarse_groups, dense_distance, match_frames, match_stack,
                                         padding_for, prepare_frame, refine_candidates, split_stack)
from keypose_flow.detect.contour import silhouette_contour
from keypose_flow.detect.detector import DetectorConfig, detect, frame_distances
from keypose_flow.detect.distance import oriented_distance_transforms
from keypose_flow.detect.edges import gradient_orientation, oriented_edges, orientation_bins
from keypose_flow.detect.nms import spatial_nms, temporal_nms
from keypose_flow.detect.weights import likelihood_ratio_weights

from .detect_shapes import clutter_frame, paste, stick_figure, toy_bank


def test_orientation_bins_wrap_modulo_pi():
    a = np.array([0.0, np.pi, np.pi / 2, -np.pi / 2, np.pi / 8 + 1e-3, np.pi - 0.01])
    assert orientation_bins(a, 8).tolist() == [0, 0, 4, 4, 1, 0]


def test_edges_of_a_rectangle_have_the_right_orientations():
    img = np.zeros((60, 80), np.uint8)
    img[20:40, 20:60] = 200
    e, b = oriented_edges(img, 8)
    assert e[30, 18:23].any() and e[18:23, 40].any()
    assert set(b[25:35, 17:23][e[25:35, 17:23]].tolist()) == {0}  # vertical side: gradient along x
    assert set(b[17:23, 30:50][e[17:23, 30:50]].tolist()) == {4}  # horizontal side
    assert (b[~e] == -1).all()


def test_distance_transform_is_truncated_and_oriented():
    e = np.zeros((50, 50), bool)
    b = np.full((50, 50), -1, np.int8)
    e[25, 25] = True
    b[25, 25] = 2
    D = oriented_distance_transforms(e, b, 8, tau=10.0, bin_penalty=3.0)
    assert D.shape == (8, 50, 50)
    assert D[2, 25, 30] == pytest.approx(5.0, abs=0.05)
    assert D[3, 25, 30] == pytest.approx(8.0, abs=0.05)  # neighbour bin: + penalty
    assert D[2, 0, 0] == 10.0 and D[6, 25, 25] == 10.0  # truncated / no edge of that bin


def test_contour_orientations_are_normal_to_the_outline():
    m = np.zeros((40, 40), bool)
    m[10:30, 12:28] = True
    xy, bins = silhouette_contour(m, 8)
    left = xy[:, 0] == 12
    mid = (xy[:, 1] > 13) & (xy[:, 1] < 27)
    assert set(bins[left & mid].tolist()) == {0}
    xy40, _ = silhouette_contour(m, 8, 40)
    assert len(xy40) == 40


@pytest.fixture(scope="module")
def cluttered():
    rng = np.random.default_rng(3)
    bank = toy_bank()
    frames = []
    truth = (170, 205)
    for sp in (0.05, 0.1, 0.15):
        f = clutter_frame(rng)
        m, a = stick_figure(80, sp)
        paste(f, m, a, truth)
        frames.append(f)
    cfg = DetectorConfig()
    stack = np.concatenate([frame_distances(f, 8, cfg) for f in frames])
    return bank, stack, truth


def test_coarse_to_fine_finds_the_shape_where_dense_does(cluttered):
    bank, stack, truth = cluttered
    m = match_stack(stack, bank.points, 12.0, stride=4)
    i = np.argmin(m.distance)
    assert bank.height_px[m.template[i]] == 80
    assert abs(m.x[i] - truth[0]) <= 1 and abs(m.y[i] - truth[1]) <= 1
    dense = dense_distance(stack, bank.points, 12.0)
    t, y, x = np.unravel_index(np.argmin(dense), dense.shape)
    assert (t, y, x) == (m.template[i], m.y[i], m.x[i])
    assert dense[t, y, x] == pytest.approx(m.distance[i], rel=1e-5)


def test_refine_matches_the_dense_map_at_every_candidate(cluttered):
    bank, stack, _ = cluttered
    dense = dense_distance(stack, bank.points, 12.0)
    frames = split_stack(stack, bank.points, 12.0, 1)
    rng = np.random.default_rng(0)
    t = rng.integers(0, len(bank), 50)
    x = rng.integers(0, 320, 50)
    y = rng.integers(0, 240, 50)
    r = refine_candidates(frames, bank.points, t, x, y, 0)
    np.testing.assert_allclose(r.distance, dense[t, y, x], rtol=1e-5, atol=1e-5)


def test_temporal_template_prefers_the_key_frame():
    """A figure opens and closes its legs; the template (open −, key, open +) peaks at the key."""
    rng = np.random.default_rng(5)
    spreads = [0.0, 0.03, 0.06, 0.09, 0.12, 0.15, 0.18, 0.21, 0.24]  # key (0.15 with ±0.05) at 5
    bg = clutter_frame(rng, n_lines=8)
    frames = []
    for sp in spreads:
        f = bg.copy()
        m, a = stick_figure(80, sp)
        paste(f, m, a, (150, 210))
        frames.append(f)
    bank = toy_bank(heights=(70, 80, 90), spreads=(0.06, 0.15, 0.24))
    frames = np.stack(frames)
    frames = frames[[0, 1, 2, 3, 4, 5, 6, 7, 8]]
    # key frame: the frame with spread 0.15 whose neighbours are 0.12/0.18 -> roughly index 5;
    # with a stride of 3 frames in the video the slots would match exactly; here we resample
    video = np.stack([frames[2], frames[5], frames[8]] * 1)
    hyp = detect(np.concatenate([video[:1], video, video[-1:]]), bank,
                 DetectorConfig(temporal_window=2, top_k=1))
    best = np.argmax(hyp["score"])
    assert hyp["frame"][best] == 2
    assert abs(hyp["u"][best] - 150) <= 1 and abs(hyp["v"][best] - 210) <= 1
    assert hyp["height_px"][best] == 80


def test_spatial_nms_groups_and_radius():
    x = np.array([0, 3, 30, 0.0])
    y = np.zeros(4)
    s = np.array([1.0, 0.9, 0.8, 0.95])
    g = np.array([0, 0, 0, 1])
    assert spatial_nms(x, y, s, 5.0, g).tolist() == [0, 3, 2]
    assert spatial_nms(x, y, s, 5.0).tolist() == [0, 2]


def test_temporal_nms_keeps_local_maxima_in_time():
    f = np.array([0, 1, 2, 10, 11])
    s = np.array([0.5, 0.9, 0.4, 0.3, 0.2])
    z = np.zeros(5)
    assert temporal_nms(f, z, z, s, 3, 10.0).tolist() == [1, 3]


def test_likelihood_ratio_weights_favour_stable_distinct_points():
    rng = np.random.default_rng(0)
    d_fg = np.stack([rng.uniform(0, 1, 20), rng.uniform(0, 1, 20), rng.uniform(5, 9, 20)], 1)
    d_bg = np.stack([rng.uniform(4, 10, 50), rng.uniform(0, 1, 50), rng.uniform(4, 10, 50)], 1)
    w = likelihood_ratio_weights(d_fg, d_bg)
    assert w.sum() == pytest.approx(1.0)
    assert w[0] > 3 * w[1] and w[0] > 3 * w[2] and (w > 0).all()


# --- the vectorised kernels against plain references (issue 18) ---------------------------------

def test_edges_bins_equal_the_whole_image_orientations():
    rng = np.random.default_rng(7)
    img = clutter_frame(rng)
    e, b = oriented_edges(img, 8, 20.0, 50.0, 1.0)
    gray = cv2.GaussianBlur(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), (0, 0), 1.0,
                            borderType=cv2.BORDER_REPLICATE)
    ref = orientation_bins(gradient_orientation(gray)[1], 8)
    np.testing.assert_array_equal(b[e], ref[e])
    assert (b[~e] == -1).all()


def test_distance_transforms_equal_the_per_bin_reference():
    rng = np.random.default_rng(2)
    e = rng.random((40, 60)) < 0.03
    b = np.where(e, rng.integers(0, 8, (40, 60)), -1).astype(np.int8)
    b[e & (b == 5)] = 4                       # bin 5 has no edges: all tau
    tau, pen = 12.0, 3.0
    raw = np.stack([cv2.distanceTransform(np.where(e & (b == k), 0, 255).astype(np.uint8),
                                          cv2.DIST_L2, cv2.DIST_MASK_5) if (e & (b == k)).any()
                    else np.full((40, 60), tau, np.float32) for k in range(8)])
    ref = np.minimum(np.minimum(np.minimum(raw, np.roll(raw, 1, 0) + pen), np.roll(raw, -1, 0) + pen), tau)
    np.testing.assert_array_equal(oriented_distance_transforms(e, b, 8, tau, pen), ref)


@pytest.mark.parametrize("stride", [4, 3, 1])
def test_coarse_maps_from_contiguous_runs_equal_the_sliced_windows(cluttered, stride):
    """The coarse pass over each plane's flat buffer gives bit for bit the maps of the (ny, nx)
    windows sliced out of the planes (the code before it), on the whole frame, on an anchor window
    and for a subset of templates."""
    bank, stack, _ = cluttered
    frames = split_stack(stack, bank.points, 12.0, stride)
    assert all(f.flat is not None for f in frames)
    got = coarse_distance(frames, bank.points)
    ref = _coarse_distance_sliced(frames, bank.points)
    assert got.dtype == ref.dtype == np.float32
    np.testing.assert_array_equal(got, ref)
    assert np.isinf(got.base[:, -1]).all()              # the spare row _local_minima erodes with
    pad = padding_for(bank.points, stride)
    nb = bank.points.n_channels // 3
    win = [prepare_frame(stack[k * nb:(k + 1) * nb], pad, 12.0, stride, window=(101, 37, 262, 229))
           for k in range(3)]
    sub = np.array([4, 0, 3])
    np.testing.assert_array_equal(coarse_distance(win, bank.points, sub),
                                  _coarse_distance_sliced(win, bank.points, sub))


@pytest.mark.parametrize("per_template", [1, 2, 3, 5, 7])
def test_local_minima_equal_a_brute_force_reference(per_template):
    rng = np.random.default_rng(4)
    n, ny, nx = 6, 9, 11
    maps = np.round(rng.random((n, ny, nx)) * 10, 1).astype(np.float32)   # ties happen
    maps[2] = 9.0                                        # a map without minima below the bound
    got = _local_minima(maps, per_template, 8.0)
    pad = np.pad(maps, ((0, 0), (1, 1), (1, 1)), constant_values=np.inf)
    rows = []
    for t in range(n):
        cands = []
        for y in range(ny):
            for x in range(nx):
                v = maps[t, y, x]
                if v < 8.0 and v <= pad[t, y:y + 3, x:x + 3].min():
                    cands.append((v, y, x))
        cands.sort(key=lambda c: (c[0], c[1] * nx + c[2]))
        rows += [(t, y, x, v) for v, y, x in cands[:per_template]]
    assert [tuple(a) for a in zip(*(g.tolist() for g in got))] == \
        [(t, y, x, float(v)) for t, y, x, v in rows]
    assert [g.dtype for g in got] == [np.int64, np.int64, np.int64, np.float32]


def test_grouped_coarse_pass(cluttered):
    bank, stack, truth = cluttered
    frames = split_stack(stack, bank.points, 12.0, 4)
    # singleton groups: the same coarse maps, the same matches as one pass per template
    single = coarse_groups(bank.points, np.arange(len(bank)))
    a = match_frames(frames, bank.points, 12.0)
    b = match_frames(frames, bank.points, 12.0, groups=single)
    order_a, order_b = np.lexsort((a.y, a.x, a.template)), np.lexsort((b.y, b.x, b.template))
    for f in ("template", "x", "y", "distance"):
        np.testing.assert_array_equal(getattr(a, f)[order_a], getattr(b, f)[order_b])
    # pairs of neighbouring heights share a pass: the shape is still found, every member refined
    groups = np.arange(len(bank)) // 2
    g = coarse_groups(bank.points, groups)
    assert g.n_groups == 3 and g.points.n_templates == 3
    # each group takes about n_coarse points in all, from all its members
    assert np.all(np.diff(g.points.start) <= 48 + 1)
    m = match_frames(frames, bank.points, 12.0, groups=g)
    i = np.argmin(m.distance)
    assert bank.height_px[m.template[i]] == 80
    assert abs(m.x[i] - truth[0]) <= 1 and abs(m.y[i] - truth[1]) <= 1
    # refined distances are the full-point distances at the returned anchors
    dense = dense_distance(stack, bank.points, 12.0)
    np.testing.assert_allclose(m.distance, dense[m.template, m.y, m.x], rtol=1e-5, atol=1e-5)
    # every member of a group with a minimum is refined there
    for t in np.unique(m.template):
        mates = np.flatnonzero(groups == groups[t])
        assert set(mates) <= set(m.template.tolist())
    with pytest.raises(ValueError, match="one group per template"):
        coarse_groups(bank.points, np.arange(3))


def test_detection_in_the_person_track_is_the_same_over_frame_chunks(monkeypatch):
    """speed (#18): the search within the person's boxes split over worker processes (chunks with their
    context frames), or over bounded chunks in this process, gives exactly the one-process hypotheses,
    with gaps in the track too."""
    from keypose_flow.body import standard_body
    from keypose_flow.detect.detector import _match_regions, search_regions
    from keypose_flow.detect.templates import BankConfig, build_bank
    from keypose_flow.detect.parallel import match_regions_chunked
    from keypose_flow.motion_model import load_shipped
    from keypose_flow.scenes.synth import SynthConfig, synthesize

    scene = synthesize(SynthConfig(activity="walking", driver="model", n_frames=12, seed=5, width=160, height=120,
                                   person_px=60.0))
    bank = build_bank(load_shipped("walking"), standard_body(), BankConfig(keys=["left_front"], views="six",
                                                                                   n_samples=1), 0)
    boxes = np.asarray(scene.groundtruth["person_box"], float)
    boxes[5:7] = np.nan                       # a gap (held) and a lost stretch at the end
    boxes[10:] = np.nan
    cfg = DetectorConfig(track_hold=1)
    group = bank.key * len(bank.view_angles) + bank.view
    norm = (bank.height_px.min() / bank.height_px) ** cfg.scale_exponent
    regions = search_regions(boxes, bank, cfg, scene.frames.shape[1:3])
    one = _match_regions(scene.frames, bank, cfg, norm, group, None, regions)
    import keypose_flow.detect.parallel as par
    for jobs, min_chunk, max_chunk in ((2, 2, 256), (1, 2, 5)):     # workers; bounded chunks in this process
        monkeypatch.setattr(par, "MAX_CHUNK", max_chunk)
        got = match_regions_chunked(scene.frames, bank, cfg, norm, group, None, regions, jobs=jobs,
                                    min_chunk=min_chunk)
        assert len(one["frame"]) > 10
        for k in one:
            np.testing.assert_array_equal(np.asarray(got[k]), np.asarray(one[k]), err_msg=k)
