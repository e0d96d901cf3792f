"""keypose_flow.placement.golf: the golfer's size from the matched templates' heights at the camera's depth."""
import numpy as np
import pytest

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.detect.bank_camera import bank_geometry
from keypose_flow.placement.golf import golf_body_scale, key_statures


def _camera(height=2.0, distance=6.0, f=420.0):
    R, t = look_at(np.array([0.5, -distance, height]), np.array([0.0, 0.0, 0.9]))
    K = intrinsics(f, 320, 240)
    return K, ground_homography(K, R, t)


@pytest.mark.parametrize("height,distance,stature", [(0.8, 8.0, 0.9), (2.0, 6.0, 1.0), (4.0, 4.5, 1.12)])
def test_the_bank_s_own_template_height_gives_back_the_stature(height, distance, stature):
    # the bank (bank_camera) sizes a body of stature s at the golfer's ground point to height_px; the
    # template of that height, matched there, says s
    K, Hg = _camera(height, distance)
    g = np.array([[0.3, 0.2], [0.25, 0.3]])
    h = [bank_geometry(K, Hg, 320, 240, apply_homography(Hg, p[None, None])[0, 0],
                       stature_range=(stature, stature)).height_px[0] for p in g]
    np.testing.assert_allclose(key_statures(K, Hg, g, np.array(h)), stature, rtol=1e-9)
    # one homography per key (a moving camera) gives the same
    np.testing.assert_allclose(key_statures(K, np.stack([Hg, Hg]), g, np.array(h)), stature, rtol=1e-9)


def test_key_statures_marks_what_it_cannot_measure():
    K, Hg = _camera()
    s = key_statures(K, Hg, np.array([[0.0, 0.0], [np.nan, 0.0]]), np.array([80.0, 80.0]))
    assert np.isfinite(s[0]) and np.isnan(s[1])
    with pytest.raises(ValueError, match="one row per key"):
        key_statures(K, Hg, np.zeros((2, 2)), np.ones(3))


def test_golf_body_scale_median_weight_bounds():
    r = golf_body_scale(np.array([0.88, 0.89, 0.95]))
    assert r.success and r.body_scale == pytest.approx(0.89)
    assert golf_body_scale(np.array([0.81, 0.81, np.nan]), weight=0.5).body_scale == pytest.approx(0.9)
    assert golf_body_scale(np.array([1.5, 1.6, 1.4])).body_scale == pytest.approx(1.2)        # clipped
    none = golf_body_scale(np.array([np.nan, np.nan]))
    assert not none.success and none.body_scale == 1.0


@pytest.mark.parametrize("name", ["golf.yaml", "golf_eval.yaml", "golf_video.yaml", "golf_real.yaml"])
def test_every_golf_pipeline_refines_the_sized_golfer(name, tmp_path):
    from pathlib import Path

    from keypose_flow.engine.runner import prepare
    root = Path(__file__).resolve().parents[2]
    pl = prepare(str(root / "pipelines" / name), cache_dir=tmp_path / "cache").pipeline
    sized = [sid for sid, st in pl.stages.items() if st.plugin_id == "placement/golf_size"]
    assert len(sized) == 1, f"{name}: no placement/golf_size stage"
    assert pl.stages["refine"].inputs["poses"][0] == sized[0]
    assert pl.stages["appearance"].inputs["poses"][0] == sized[0]
    # the size is measured on the hypotheses the linker linked (their indices are the track's)
    assert pl.stages[sized[0]].inputs["hypotheses"][0] == pl.stages["link"].inputs["hypotheses"][0]


def _standing_figure(h=60, w=16):
    """A dark figure on a light, noisy ground: a trunk and two feet (rows 0..h-1 of its mask, the anchor at
    the soles' row below the mask's bottom centre)."""
    m = np.zeros((h + 2, w + 8), bool)
    m[1:h - 6, 6:w + 2] = True                           # trunk and legs
    m[h - 6:h + 1, 3:9] = True                           # left foot, soles on row h
    m[h - 6:h + 1, w - 1:w + 5] = True                   # right foot
    return m


@pytest.mark.parametrize("start_offset", [-4, -2, 3, 5])
def test_feet_row_finds_the_soles_from_a_match_off_by_pixels(start_offset):
    from keypose_flow.detect.contour import silhouette_contour
    from keypose_flow.detect.detector import DetectorConfig, frame_distances
    from keypose_flow.placement.golf import feet_row

    n_bins = 8
    m = _standing_figure()
    ay, ax = 60, 12                                      # the anchor: soles' row, figure's centre column
    xy, b = silhouette_contour(m, n_bins)
    dx, dy = xy[:, 0] - ax, xy[:, 1] - ay
    rng = np.random.default_rng(0)
    img = np.full((200, 240, 3), 190, np.uint8) + rng.integers(0, 12, (200, 240, 3)).astype(np.uint8)
    x0, y0 = 120, 150                                    # the figure's anchor in the image
    img[y0 - ay:y0 - ay + m.shape[0], x0 - ax:x0 - ax + m.shape[1]][m] = 40
    D1 = frame_distances(img, n_bins, DetectorConfig())
    D = np.concatenate([D1, D1, D1])
    # the trunk is matched at the right row, the feet alone say so from a wrong start
    y, ok = feet_row(D, dx, dy, b, x0, y0 + start_offset, height_px=float(m.shape[0]), band=0.12, search=8)
    assert ok and abs(y - y0) <= 0.5
    # a search too narrow to reach the soles' row moves nothing and says so
    y, ok = feet_row(D, dx, dy, b, x0, y0 + start_offset, height_px=float(m.shape[0]), search=1)
    assert not ok and y == y0 + start_offset


def test_feet_row_rejects_mismatched_points():
    from keypose_flow.placement.golf import feet_row

    D = np.zeros((24, 50, 50), np.float32)
    with pytest.raises(ValueError, match="one entry per contour point"):
        feet_row(D, np.zeros(3), np.zeros(4), np.zeros(3), 10, 10, 40)
    with pytest.raises(ValueError, match="channels"):
        feet_row(D, np.zeros(3), np.zeros(3), np.full(3, 30), 10, 10, 40)
    y, ok = feet_row(D, np.zeros(2), np.zeros(2), np.zeros(2), 10, 10, 40)    # too few feet points
    assert not ok and y == 10


def test_depth_from_stature_puts_a_standard_body_at_its_distance_and_weighs_by_sigma():
    from keypose_flow.placement.golf import depth_from_stature

    K, Hg = _camera(0.8, 8.0)                             # a low camera: 5.7° to the golfer's mid-height
    truth = np.array([0.3, 0.2])
    h = bank_geometry(K, Hg, 320, 240, apply_homography(Hg, truth[None, None])[0, 0],
                      stature_range=(1.0, 1.0)).height_px[0]
    C = np.array([0.5, -8.0])                             # the camera's foot
    d = (truth - C) / np.linalg.norm(truth - C)
    near = truth - 0.4 * d                                # the keys' anchors 40 cm too near
    r = depth_from_stature(K, Hg, near, np.array([h, h, np.nan]), anchor_sigma_tan=0.25, stature_sigma=0.05)
    assert r.success
    # the heights of a standard body at the true place put it back there
    assert r.distance_stature == pytest.approx(np.linalg.norm(truth - C), abs=0.01)
    assert r.distance == pytest.approx(np.linalg.norm(near - C), abs=1e-9)
    # the two distances combine by their variances, along the line of sight only
    w = 1 / r.sigma_feet ** 2 / (1 / r.sigma_feet ** 2 + 1 / r.sigma_stature ** 2)
    lam = w * r.distance + (1 - w) * r.distance_stature
    np.testing.assert_allclose(r.ground_xy, C + lam * d, atol=1e-9)
    assert 0 < np.dot(r.shift, d) < 0.4 and abs(r.shift[0] * d[1] - r.shift[1] * d[0]) < 1e-9
    # a tighter prior pulls harder; at the truth it barely moves
    r2 = depth_from_stature(K, Hg, near, np.array([h]), 0.25, 0.01)
    assert np.dot(r2.shift, d) > np.dot(r.shift, d)
    assert np.linalg.norm(depth_from_stature(K, Hg, truth, np.array([h]), 0.25, 0.05).shift) < 0.01


def test_depth_from_stature_keeps_the_place_when_it_cannot_measure():
    from keypose_flow.placement.golf import depth_from_stature

    K, Hg = _camera(0.8, 8.0)
    g = np.array([0.3, 0.2])
    for heights, sigma in ((np.array([80.0]), 0.0), (np.array([np.nan]), 0.05), (np.zeros(0), 0.05)):
        r = depth_from_stature(K, Hg, g, heights, 0.25, sigma)
        assert not r.success and np.array_equal(r.ground_xy, g) and not r.shift.any()


def test_golf_size_stage_moves_the_golfer_along_the_line_of_sight_with_the_stature_prior():
    """placement/golf_size: the keys' anchors 40 cm too near a low camera, their templates the height of a
    standard body at the true place; stature_sigma 0 keeps the place (the size reads small), > 0 moves every
    frame's root by one shift along the line of sight and measures the size there."""
    from keypose_flow.artefacts import Registration
    from keypose_flow.engine.stage import Context
    from keypose_flow.linking.common import Track
    from keypose_flow.motion_model import load_shipped
    from keypose_flow.refine.poses import poses_artefact, reference_root_xy
    from keypose_flow_plugins.placement.golf_size import GolfSize

    K, Hg = _camera(0.8, 8.0)
    truth = np.array([0.3, 0.2])
    C = np.array([0.5, -8.0])
    d = (truth - C) / np.linalg.norm(truth - C)
    near = truth - 0.4 * d
    h = bank_geometry(K, Hg, 320, 240, apply_homography(Hg, truth[None, None])[0, 0],
                      stature_range=(1.0, 1.0)).height_px[0]
    T, frames = 30, np.array([5, 15, 25])
    model = load_shipped("golf")
    poses = poses_artefact(model, np.linspace(0.0, 1.0, T), np.zeros((T, model.n_components)),
                           np.broadcast_to(near, (T, 2)), np.zeros(T), np.ones(T, bool))
    n = 3
    hyp = {"frame": frames, "height_px": np.full(n, h)}
    track = Track(hypothesis=np.arange(n), frame=frames, ground_xy=np.broadcast_to(near, (n, 2)).copy(),
                  heading=np.zeros(n), alpha=np.zeros((n, model.n_components)), key=np.arange(n),
                  rejected=np.zeros(n, bool), message="toy").to_artefact()
    track["frame_heading"] = np.zeros(n)
    scene = {"frames": np.zeros((T, 240, 320, 3), np.uint8), "fps": 25.0, "width": 320, "height": 240, "K": K,
             "ref_frame": 0, "H_ground_ref": Hg, "static_camera": True, "name": "toy"}
    inputs = {"scene": scene, "registration": Registration.static_camera(T, Hg).to_artefact(), "track": track,
              "hypotheses": hyp, "poses": poses, "motion_model": model.to_artefact()}
    out = {}
    for sigma in (0.0, 0.046):
        out[sigma] = GolfSize().run(inputs, GolfSize.Params(stature_sigma=sigma), Context("size"))["poses"]
    off, on = out[0.0], out[0.046]
    def ground(p):          # the model's ground reference point of each frame (the poses are scaled about it)
        return reference_root_xy(model, p["phase"], p["alpha"], p["root_pos"], p["heading"], float(p["body_scale"]))

    np.testing.assert_allclose(off["golf_depth_shift"], 0.0)
    np.testing.assert_allclose(ground(off), np.broadcast_to(near, (T, 2)), atol=1e-9)
    shift = np.asarray(on["golf_depth_shift"])
    assert 0.05 < np.dot(shift, d) < 0.4 and abs(shift[0] * d[1] - shift[1] * d[0]) < 1e-9
    np.testing.assert_allclose(ground(on), np.broadcast_to(near + shift, (T, 2)), atol=1e-9)
    # measured farther, the same heights say a taller golfer (towards the true 1.0)
    assert float(off["body_scale"]) < float(on["body_scale"]) <= 1.0 + 1e-6
