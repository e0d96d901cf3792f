"""check/sanity's findings about the other people in the frame (keypose_flow.persons.sanity):
pose_on_other_person, pose_far_from_person, detections_on_other_person."""
import numpy as np

from keypose_flow.persons.sanity import check_poses, other_person_boxes, pose_boxes

T = 60


def _uv(T, u, top=100.0, feet=190.0):
    """Markers (T, 15, 2) of an upright body centred at column u (T,), 20 px wide."""
    uv = np.zeros((T, 15, 2))
    uv[..., 0] = np.asarray(u, float)[:, None] + np.linspace(-10, 10, 15)[None]
    uv[..., 1] = np.linspace(top, feet, 15)
    uv[:, 2, 1] = top
    uv[:, 11, 1] = uv[:, 14, 1] = feet
    return uv


def _box(u, top=95.0, bottom=192.0, half=20.0):
    return np.array([u - half, top, u + half, bottom])


def _tracks(target_u, other_u, every=10):
    """Two candidate tracks seen every ``every`` frames: the target (index 0) and another person."""
    tr = np.full((2, T, 4), np.nan)
    for t in range(0, T, every):
        tr[0, t] = _box(target_u[t])
        tr[1, t] = _box(other_u[t])
    return tr


def _codes(findings):
    return {f.code for f in findings}


def test_poses_on_the_target_raise_nothing_with_another_person_near():
    her = np.full(T, 160.0)
    other = np.full(T, 215.0)            # a passer-by standing beside her, boxes touching hers
    boxes = np.stack([_box(u) for u in her])
    _, f = check_poses(np.ones(T, bool), _uv(T, her), boxes, tracks=_tracks(her, other), target=0,
                       image_support=np.full(T, 0.4))
    assert f == []


def test_poses_on_another_person_are_named():
    her = np.full(T, 160.0)
    other = np.full(T, 260.0)
    boxes = np.stack([_box(u) for u in her])
    _, f = check_poses(np.ones(T, bool), _uv(T, other), boxes, tracks=_tracks(her, other), target=0)
    assert "pose_on_other_person" in _codes(f)
    (x,) = [x for x in f if x.code == "pose_on_other_person"]
    assert x.details["n_frames"] == 6 and x.details["n_sighted"] == 6
    assert "pose_far_from_person" not in _codes(f)      # it is on someone: the more specific finding


def test_poses_away_from_every_person_for_a_run_are_named():
    her = np.full(T, 160.0)
    pose_u = her.copy()
    pose_u[20:35] = 40.0                 # 15 frames on empty background
    boxes = np.stack([_box(u) for u in her])
    _, f = check_poses(np.ones(T, bool), _uv(T, pose_u), boxes, tracks=_tracks(her, np.full(T, 280.0)), target=0)
    (x,) = [x for x in f if x.code == "pose_far_from_person"]
    assert x.details["runs"] == [[20, 34]]
    # a shorter excursion (the body a few frames off at a crossing) is not reported
    pose_u = her.copy()
    pose_u[20:25] = 40.0
    _, f = check_poses(np.ones(T, bool), _uv(T, pose_u), boxes)
    assert "pose_far_from_person" not in _codes(f)


def test_detections_on_another_person_are_told_from_clutter():
    her = np.full(T, 160.0)
    other = np.full(T, 260.0)
    boxes = np.stack([_box(u) for u in her])
    det_f = np.array([10, 25, 42])
    det_uv = np.array([[160.0, 190.0], [262.0, 188.0], [40.0, 190.0]])   # on her, on the other, on nothing
    _, f = check_poses(np.ones(T, bool), _uv(T, her), boxes, det_frame=det_f, det_uv=det_uv,
                       tracks=_tracks(her, other), target=0)
    codes = {x.code: x for x in f}
    assert codes["detections_on_other_person"].details["frames"] == [25]      # held from the sighting at 20
    assert codes["detections_far_from_person"].details["frames"] == [42]
    # without the other tracks both far detections are clutter, as before
    _, f = check_poses(np.ones(T, bool), _uv(T, her), boxes, det_frame=det_f, det_uv=det_uv)
    assert {x.code: x for x in f}["detections_far_from_person"].details["frames"] == [25, 42]


def test_a_second_track_of_the_target_herself_is_not_another_person():
    her = np.full(T, 160.0)
    boxes = np.stack([_box(u) for u in her])
    tr = _tracks(her, her + 3.0)          # a duplicate track on her (HOG's two windows)
    others = other_person_boxes(tr, 0, boxes)
    assert others.shape == (1, T, 4) and not np.isfinite(others).any()
    _, f = check_poses(np.ones(T, bool), _uv(T, her + 3.0), boxes, tracks=tr, target=0)
    assert f == []


def test_pose_boxes_span_the_markers_and_skip_missing_frames():
    uv = _uv(4, np.full(4, 100.0))
    uv[2, 3] = np.nan
    b = pose_boxes(uv)
    np.testing.assert_allclose(b[0], [90.0, 100.0, 110.0, 190.0])
    assert np.isnan(b[2]).all()
