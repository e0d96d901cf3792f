"""linker/golf_pair on a static scene: the swing is linked where the golfer moves (mover_radius)."""
import numpy as np

from keypose_flow.artefacts import Registration
from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.engine.stage import Context
from keypose_flow_plugins.linker.golf_pair import GolfPairLinker


def _scene(T=60, W=320, H=240):
    R, t = look_at(np.array([0.0, -5.0, 2.0]), np.array([0.0, 0.0, 0.9]))
    K = intrinsics(400.0, W, H)
    Hg = ground_homography(K, R, t)
    Hg = Hg / Hg[2, 2]
    rng = np.random.default_rng(1)
    frames = np.repeat(rng.integers(90, 110, (1, H, W, 3)).astype(np.uint8), T, 0)
    u0, v0 = apply_homography(Hg, np.array([[[0.0, 0.0]]]))[0, 0]
    for k in range(T):                             # the golfer (a bright blob over the origin) sways
        x = int(u0 - 10 + 8 * np.sin(k / 4))
        frames[k, int(v0) - 80:int(v0), x:x + 20] = 240
    scene = {"frames": frames, "fps": 25.0, "width": W, "height": H, "K": K, "ref_frame": 0, "H_ground_ref": Hg,
             "static_camera": True, "name": "toy"}
    return scene, Hg


def _hyps(Hg):
    """A swing at the golfer (ground origin, scores 0.5) and a stronger one 2.5 m to the side (0.6)."""
    rows = []
    for (x, y), s in (((0.0, 0.0), 0.5), ((2.5, 0.0), 0.6)):
        for f, k in ((10, 0), (25, 1), (45, 2)):
            uv = apply_homography(Hg, np.array([[[x, y]]]))[0, 0]
            rows.append((f, uv[0], uv[1], k, s))
    a = np.array(rows)
    n = len(a)
    return {"frame": a[:, 0].astype(np.int64), "u": a[:, 1], "v": a[:, 2], "scale": np.zeros(n, np.int64),
            "height_px": np.full(n, 90.0), "view": np.zeros(n, np.int64), "view_angle": np.zeros(n),
            "key": a[:, 3].astype(np.int64), "score": a[:, 4], "distance": 1 / a[:, 4], "alpha": np.zeros((n, 5)),
            "template": np.zeros(n, np.int64), "n_frames": 60, "key_names": np.array(["address", "top", "finish"]),
            "key_heading_offset": np.zeros(3)}


def _run(**params):
    scene, Hg = _scene()
    inputs = {"hypotheses": _hyps(Hg), "scene": scene,
              "registration": Registration.static_camera(60, Hg).to_artefact()}
    p = GolfPairLinker.Params(timing_sigma=0.0, hold_weight=0.0, top_from_image=False, **params)
    return GolfPairLinker().run(inputs, p, Context("link"))["track"]


def test_the_swing_is_linked_where_the_golfer_moves():
    tr = _run()
    np.testing.assert_array_equal(tr["hypothesis"], [0, 1, 2])
    assert np.abs(tr["ground_xy"]).max() < 0.05
    # without the prior the stronger swing elsewhere wins
    off = _run(mover_radius=0.0)
    np.testing.assert_array_equal(off["hypothesis"], [3, 4, 5])


def test_no_swing_near_the_golfer_links_all_hypotheses():
    """The hypotheses near where the golfer moves hold no whole swing (here: address and finish 1 frame
    apart, under min_gap): rather than no track at all, every hypothesis is linked (warned)."""
    scene, Hg = _scene()
    hyp = _hyps(Hg)
    hyp["frame"] = np.array([10, 25, 11, 10, 25, 45], np.int64)      # the near swing's finish at frame 11
    inputs = {"hypotheses": hyp, "scene": scene, "registration": Registration.static_camera(60, Hg).to_artefact()}
    p = GolfPairLinker.Params(timing_sigma=0.0, hold_weight=0.0, top_from_image=False)
    ctx = Context("link")
    tr = GolfPairLinker().run(inputs, p, ctx)["track"]
    assert tr["success"]
    np.testing.assert_array_equal(tr["hypothesis"], [3, 4, 5])
    assert "mover_no_swing" in [d.code for d in ctx.diagnostics]


def test_the_swing_keeps_one_frame_heading():
    """one_stance: the address matched a view 34° from the top's and the finish's; the three keys' frame
    headings become their circular mean (the feet stay planted), the hip-line headings keep the keys'
    offsets."""
    scene, Hg = _scene()
    hyp = _hyps(Hg)
    hyp["view_angle"] = np.array([0.6, -0.7, 1.6, 0.0, -0.7, 1.6])     # the hip line turns with the keys
    hyp["key_heading_offset"] = np.array([0.0, -0.7, 1.6])
    inputs = {"hypotheses": hyp, "scene": scene, "registration": Registration.static_camera(60, Hg).to_artefact()}
    out = {}
    for one in (False, True):
        p = GolfPairLinker.Params(timing_sigma=0.0, hold_weight=0.0, top_from_image=False, one_stance=one)
        tr = GolfPairLinker().run(inputs, p, Context("link"))["track"]
        np.testing.assert_array_equal(tr["hypothesis"], [0, 1, 2])
        out[one] = (np.asarray(tr["frame_heading"]), np.asarray(tr["heading"]))
    own, one = out[False][0], out[True][0]
    np.testing.assert_allclose(own - own[1], [0.6, 0.0, 0.0], atol=1e-9)      # each key its own view
    np.testing.assert_allclose(one, one[0], atol=1e-12)
    np.testing.assert_allclose(one[0] - own[1], np.angle(np.exp(0.6j) + 2) , atol=1e-9)
    np.testing.assert_allclose(np.angle(np.exp(1j * (out[True][1] - one))), [0.0, -0.7, 1.6], atol=1e-9)


def test_address_feet_moves_the_address_anchor_to_its_template_s_feet():
    """address_feet: the frames show the address template's own contour (dark points, still), its
    hypothesis 3 px below them; 'key' moves the address's ground point to the drawn row along its image
    column and leaves the other keys, 'off' moves nothing."""
    import cv2

    from keypose_flow.body import standard_body
    from keypose_flow.detect.templates import BankConfig, build_bank
    from keypose_flow.motion_model import load_shipped

    bank = build_bank(load_shipped("golf"), standard_body(),
                      BankConfig(keys=["address", "top", "finish"], n_scales=1, n_samples=1, n_variations=0,
                                 n_clutter=0, views="eight", weights="uniform"), 0)
    t = int(np.flatnonzero((bank.key == 0) & (bank.view == 3))[0])
    scene, Hg = _scene()
    hyp = _hyps(Hg)
    x0, y0 = (int(round(c)) for c in (hyp["u"][0], hyp["v"][0]))
    img = np.full(scene["frames"].shape[1:], 200, np.uint8)
    p = bank.points
    a, b = p.start[t], p.start[t + 1]
    img[y0 + p.dy[a:b], x0 + p.dx[a:b]] = 30
    img = cv2.dilate(255 - img, np.ones((2, 2), np.uint8))
    scene["frames"] = np.repeat((255 - img)[None], len(scene["frames"]), 0)
    hyp["template"] = np.full(len(hyp["frame"]), t, np.int64)
    hyp["v"] = hyp["v"] + 3.0                              # every key's match 3 px below the drawn feet
    hyp["score"] = np.where(np.arange(len(hyp["frame"])) < 3, 0.6, 0.2)     # the swing at the origin
    reg = Registration.static_camera(60, Hg).to_artefact()
    out = {}
    for mode in ("off", "key"):
        prm = GolfPairLinker.Params(timing_sigma=0.0, hold_weight=0.0, top_from_image=False, mover_radius=0.0,
                                    view_interpolation=False, address_feet=mode)
        inputs = {"hypotheses": hyp, "scene": scene, "registration": reg, "templates": bank.to_artefact()}
        tr = GolfPairLinker().run(inputs, prm, Context("link"))["track"]
        np.testing.assert_array_equal(tr["hypothesis"], [0, 1, 2])
        out[mode] = np.asarray(tr["ground_xy"], float)
    np.testing.assert_allclose(out["key"][1:], out["off"][1:], atol=1e-12)
    uv = apply_homography(Hg, out["key"][:1, None])[0, 0]
    assert abs(uv[0] - hyp["u"][0]) < 1e-6               # along the image column
    assert abs(uv[1] - y0) <= 1.0 and abs(uv[1] - (y0 + 3.0)) >= 2.0
