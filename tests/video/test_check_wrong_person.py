"""check/sanity: every way the skeleton can land on a tree or a passer-by raises a finding a user sees.

A synthetic person walks across a level camera's view; the stage runs on her poses and track, then on
the same with one fault each: the body's image support lost for a run of frames while the clip's median
stays high (``image_support_lost``; ``low_image_support`` judges the median only), the track jumping
onto something else (``person_track_jump``), another person's track passing next to her
(``other_person_near``). Each finding is absent on the clean clip and present, naming its frames, on the
faulty one (none of the three existed before 2026-12-18f: the faulty clips were silent).
"""
import numpy as np
import pytest

from keypose_flow.calibration.geometry import level_camera
from keypose_flow.engine.stage import Context
from keypose_flow.export.poses2d import project_markers
from keypose_flow_plugins.check.sanity import SanityCheck, support_lost, track_jumps

T = 60
W, H = 320, 240


def _clip():
    """(scene, poses, persons) of a person walking across the view at 5 m, 1.2 m/s."""
    K, R, t, Hg = level_camera(300.0, np.radians(8.0), 0.0, 1.5, W, H)
    x = -1.5 + 1.2 * np.arange(T) / 25.0
    z = np.linspace(0.0, 1.7, 15)
    mk = np.zeros((T, 15, 3))
    mk[..., 0] = x[:, None] + 0.1 * np.sin(np.arange(15))[None]
    mk[..., 1] = 5.0
    mk[..., 2] = z[None]
    Hs = np.broadcast_to(Hg, (T, 3, 3))
    uv, _ = project_markers(mk, K, Hs, 1.0)
    boxes = np.c_[uv[..., 0].min(1) - 2, uv[..., 1].min(1) - 2, uv[..., 0].max(1) + 2, uv[..., 1].max(1) + 2]
    scene = {"K": K, "H_ground_ref": Hg, "static_camera": True, "scale": 1.0, "fps": 25.0}
    rng = np.random.default_rng(0)
    poses = {"markers": mk, "root_pos": mk[:, 0], "valid": np.ones(T, bool),
             "image_support": 0.5 + 0.05 * rng.standard_normal(T)}
    tracks = np.full((1, T, 4), np.nan)
    tracks[0, ::5] = boxes[::5]
    persons = {"boxes": boxes.copy(), "boxes_scene": boxes.copy(), "tracks": tracks, "target": 0,
               "shift_px": np.zeros((T, 2)), "scale": 1.0}
    return scene, poses, persons


def _codes(scene, poses, persons):
    ctx = Context("check")
    SanityCheck().run({"scene": scene, "poses": poses, "persons": persons}, SanityCheck.Params(), ctx)
    return {d.code: d for d in ctx.diagnostics}


def test_clean_clip_raises_none_of_the_three():
    codes = _codes(*_clip())
    assert not {"image_support_lost", "person_track_jump", "other_person_near"} & set(codes)


def test_support_lost_for_a_run_while_the_median_is_high():
    scene, poses, persons = _clip()
    poses["image_support"][20:32] = 0.02          # 12 frames on a tree: the median stays ~0.5
    codes = _codes(scene, poses, persons)
    assert "low_image_support" not in codes       # the median check alone was silent
    d = codes["image_support_lost"]
    assert d.details["runs"] == [[20, 31]] and "20-31" in d.message
    # a shorter dip (7 frames) is not a run
    assert support_lost(np.ones(T, bool), np.r_[np.full(20, 0.5), np.full(7, 0.01), np.full(33, 0.5)],
                        0.08, 8) == []


def test_track_jump_onto_something_else():
    scene, poses, persons = _clip()
    b = persons["boxes_scene"]
    b[40:] += np.array([90.0, 0.0, 90.0, 0.0])    # the track hops 90 px (over 1 box height) sideways
    codes = _codes(scene, poses, persons)
    assert codes["person_track_jump"].details["frames"] == [40]
    # the camera's own pan (shift_px) is not a jump
    shift = np.zeros((T, 2))
    shift[40] = [90.0, 0.0]
    assert track_jumps(b, shift, 0.35, 0.25) == []
    # a size change of the box (a child, a tree trunk's box) is one too
    b2 = _clip()[2]["boxes_scene"]
    b2[30:, 1] -= 0.6 * (b2[30:, 3] - b2[30:, 1])
    assert track_jumps(b2, None, 0.35, 0.25)[0].details["frames"] == [30]


def _with_other(beside):
    """(scene, poses, persons) with a second person's track ``beside`` her box heights to her side on
    frames 25 and 30."""
    scene, poses, persons = _clip()
    other = np.full((T, 4), np.nan)
    h = persons["boxes"][:, 3] - persons["boxes"][:, 1]
    other[25:35:5] = persons["boxes"][25:35:5] + np.c_[beside * h, 0 * h, beside * h, 0 * h][25:35:5]
    persons["tracks"] = np.concatenate([persons["tracks"], other[None]], axis=0)
    return scene, poses, persons


def test_another_person_next_to_her():
    scene, poses, persons = _with_other(0.4)
    codes = _codes(scene, poses, persons)
    d = codes["other_person_near"]
    assert d.details["frames"] == [25, 30]
    # far away (3 box heights) it is not near
    assert "other_person_near" not in _codes(*_with_other(3.0))


@pytest.mark.parametrize("bad", [np.nan, None])
def test_no_support_measured_is_no_finding(bad):
    v = np.ones(T, bool)
    assert support_lost(v, None if bad is None else np.full(T, bad), 0.08, 8) == []


def _grow(b, frames, k):
    """Boxes ``b`` with the rows ``frames`` made ``k`` times as tall about their feet."""
    b = b.copy()
    h = b[frames, 3] - b[frames, 1]
    b[frames, 1] = b[frames, 3] - k * h
    return b


def test_a_pyramid_step_of_hog_is_not_a_jump():
    """HOG flipping between neighbouring pyramid levels on her (x1.33, as on stress w05) is her, not a switch;
    persons/hog links such boxes as one person (up to 4/3), so the default must not call them a jump."""
    scene, poses, persons = _clip()
    b = _grow(persons["boxes_scene"], np.arange(31, T, 2), 4 / 3)      # every other frame a level up
    persons["boxes_scene"] = b
    persons["source"] = np.ones(T, int)
    assert "person_track_jump" not in _codes(scene, poses, persons)
    # ... while a x1.6 change between two HOG sightings still is (a child, a trunk's box)
    persons["boxes_scene"] = _grow(_clip()[2]["boxes_scene"], np.arange(30, T), 1.6)
    assert _codes(scene, poses, persons)["person_track_jump"].details["frames"] == [30]


def test_size_is_judged_between_hog_sightings_only():
    """A foreground blob's box (source 2) beside HOG boxes differs in size on a good track: with ``source``
    the size rule skips those pairs; without it (None) every pair is judged, as before."""
    b = _grow(_clip()[2]["boxes_scene"], np.arange(20, 30), 1.6)          # frames 20-29 a blob's taller box
    src = np.ones(T, int)
    src[20:30] = 2
    assert track_jumps(b, None, 0.35, 0.35, src) == []
    assert track_jumps(b, None, 0.35, 0.35)[0].details["frames"] == [20, 30]
    src[20:30] = 1                                                          # the same boxes from HOG: a jump
    assert track_jumps(b, None, 0.35, 0.35, src)[0].details["frames"] == [20, 30]
    # the move rule does not depend on the source
    moved = _clip()[2]["boxes_scene"] + np.where(np.arange(T)[:, None] >= 40, [90.0, 0, 90.0, 0], 0)
    src[:] = 2
    assert track_jumps(moved, None, 0.35, 0.35, src)[0].details["frames"] == [40]


def test_a_long_gap_allows_a_longer_move():
    """Across a gap of missed sightings she walks on: the move allowance grows 0.05 box heights a frame."""
    b = _clip()[2]["boxes_scene"].copy()
    h = float(np.median(b[:, 3] - b[:, 1]))
    b[21:40] = np.nan                                  # not seen for 19 frames
    b[40:] += [0.5 * h, 0, 0.5 * h, 0]                 # 0.5 box heights beyond her walk (0.56 over the gap)
    assert track_jumps(b, None, 0.35, 0.35) == []      # allowance 0.35 + 0.05 * 19 = 1.3 (+ her own walk)
    c = _clip()[2]["boxes_scene"].copy()
    c[40:] += [0.5 * h, 0, 0.5 * h, 0]                 # the same move from one frame to the next is a jump
    assert track_jumps(c, None, 0.35, 0.35)[0].details["frames"] == [40]


def test_another_person_near_only_where_her_pose_is_not_valid_is_silent():
    scene, poses, persons = _with_other(0.4)
    poses["valid"] = np.ones(T, bool)
    poses["valid"][22:38] = False                      # she is hidden there: no pose to switch
    assert "other_person_near" not in _codes(scene, poses, persons)


def test_the_stage_passes_the_tracks_sources():
    """Through the stage: a blob's taller boxes (source 2) on frames 20-29 raise nothing; as HOG's they do."""
    scene, poses, persons = _clip()
    persons["boxes_scene"] = _grow(persons["boxes_scene"], np.arange(20, 30), 1.6)
    persons["source"] = np.where((np.arange(T) >= 20) & (np.arange(T) < 30), 2, 1)
    assert "person_track_jump" not in _codes(scene, poses, persons)
    persons["source"] = np.ones(T, int)
    assert _codes(scene, poses, persons)["person_track_jump"].details["frames"] == [20, 30]
