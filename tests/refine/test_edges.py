"""The edge term: visible (depth-ordered) contours against the image's edges."""
import cv2
import numpy as np
import pytest

from keypose_flow.body import BodyModel
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.edges import EdgeMaps, EdgeSettings, body_seams, image_edges
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.refine.objective import ImageTerms

W, H = 240, 180


def camera():
    R, t = look_at([0.0, -6.0, 1.0], [0.0, 0.0, 1.0])
    return Camera(intrinsics(400.0, W, H), R, t, W, H)


def stick_body(radii):
    """A body whose part p runs from joint 2p to joint 2p + 1 (joints given directly)."""
    P = len(radii)
    Wt = np.zeros((P, 2, 2 * P))
    for p in range(P):
        Wt[p, 0, 2 * p] = Wt[p, 1, 2 * p + 1] = 1.0
    return BodyModel(tuple(f"p{p}" for p in range(P)), np.asarray(radii, float), Wt,
                     tuple(f"j{i}" for i in range(2 * P)))


def paint(terms, joints, levels):
    """A frame showing the rendered parts (nearest wins) in grey levels ``levels[p]`` on black."""
    packed, _, _ = terms.render(joints[None], np.zeros(1, int))
    lab, (u0, v0) = packed.labels(0)
    img = np.zeros((H, W), np.uint8)
    lut = np.concatenate([[0], levels]).astype(np.uint8)
    img[v0:v0 + lab.shape[0], u0:u0 + lab.shape[1]] = lut[lab]
    return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)


def terms_for(body, frame, rest, seam_radius=2.0):
    frames = frame[None]
    hist = np.full((body.n_parts, 4, 4, 4), 1.0 / 64)
    lik = PixelLikelihood(frames, hist, "bgr", background_hist=np.full((4, 4, 4), 1.0 / 64))
    maps = EdgeMaps(frames, 1, EdgeSettings(edge_truncation=6.0, edge_background=False))
    return ImageTerms(body, [camera()], lik, maps, rest, seam_radius)


# a long near bar crossing a far bar (the near one at y = -0.5, nearer the camera at y = -6)
CROSS = np.array([[-0.8, -0.5, 1.0], [0.8, -0.5, 1.0],        # part 0: horizontal, near
                  [0.0, 0.5, 0.3], [0.0, 0.5, 1.7]])           # part 1: vertical, far
BODY2 = stick_body([[0.12, 0.12], [0.12, 0.12]])


def edge_cost(body, joints, frame, rest=None, seam_radius=2.0):
    rest = joints if rest is None else rest
    t = terms_for(body, frame, rest, seam_radius)
    return float(t(joints[None], np.zeros(1, int))[1][0])


def test_aligned_pose_beats_shifted_pose():
    t0 = terms_for(BODY2, np.zeros((H, W, 3), np.uint8), CROSS + [0, 0, 5.0])    # rest far apart: no seam
    frame = paint(t0, CROSS, [200, 110])
    rest = CROSS + [[0, 0, 0], [0, 0, 0], [0, 0, 5.0], [0, 0, 5.0]]
    aligned = edge_cost(BODY2, CROSS, frame, rest)
    assert aligned < 0.2              # Canny puts an edge within a pixel of the boundary
    for d in ([0.08, 0, 0], [0, 0, 0.08], [0.0, 0.0, -0.05]):
        assert edge_cost(BODY2, CROSS + d, frame, rest) > aligned + 0.1


def test_occluded_contours_do_not_count():
    # the image shows the near bar over the far one; the same bars with the depth order swapped
    # cover the same pixels, but their visible internal contour is the other bar's
    rest = CROSS + [[0, 0, 0], [0, 0, 0], [0, 0, 5.0], [0, 0, 5.0]]
    t0 = terms_for(BODY2, np.zeros((H, W, 3), np.uint8), rest)
    frame = paint(t0, CROSS, [150, 150]) // 2 + paint(t0, CROSS, [60, 90]) // 2   # a faint internal edge
    swapped = CROSS.copy()
    swapped[:2, 1] = 0.5            # near bar moved behind ...
    swapped[2:, 1] = -0.5           # ... the far one
    packed_a, _, _ = t0.render(CROSS[None], np.zeros(1, int))
    packed_b, _, _ = t0.render(swapped[None], np.zeros(1, int))
    assert (packed_a.labels(0)[0] > 0).sum() == pytest.approx((packed_b.labels(0)[0] > 0).sum(), rel=0.03)
    right = edge_cost(BODY2, CROSS, frame, rest)
    wrong = edge_cost(BODY2, swapped, frame, rest)
    assert right < 0.2 and wrong > right + 0.1


def test_a_hidden_part_adds_no_contour():
    # a small far part entirely behind a big near one: its outline is hidden and is not scored
    body = stick_body([[0.3, 0.3], [0.05, 0.05]])
    joints = np.array([[-0.2, -0.5, 1.0], [0.2, -0.5, 1.0], [-0.05, 0.5, 1.0], [0.05, 0.5, 1.0]])
    rest = joints + [[0, 0, 0], [0, 0, 0], [0, 0, 5.0], [0, 0, 5.0]]
    t = terms_for(body, np.zeros((H, W, 3), np.uint8), rest)
    alone = body_only = stick_body([[0.3, 0.3]])
    t_alone = terms_for(alone, np.zeros((H, W, 3), np.uint8), rest[:2])
    from keypose_flow.refine.edges import edge_costs
    packed, uv, _ = t.render(joints[None], np.zeros(1, int))
    _, n_both = edge_costs(packed, np.zeros(1, int), t.edges, uv)
    packed1, uv1, _ = t_alone.render(joints[None, :2], np.zeros(1, int))
    _, n_alone = edge_costs(packed1, np.zeros(1, int), t_alone.edges, uv1)
    assert n_both[0] == n_alone[0] > 0
    del body_only


def test_seams_between_connected_parts_are_not_edges():
    # two connected parts (a thigh and a shin) in one colour: the label boundary at the knee is no edge
    body = stick_body([[0.08, 0.06], [0.06, 0.05]])
    knee = [0.15, -0.5, 0.5]
    joints = np.array([[0.0, -0.5, 0.95], knee, knee, [0.05, -0.5, 0.05]])
    t0 = terms_for(body, np.zeros((H, W, 3), np.uint8), joints)
    frame = paint(t0, joints, [160, 160])
    pairs, _, _ = body_seams(body, joints)
    assert pairs.tolist() == [[0, 1]]
    with_seams = edge_cost(body, joints, frame, joints, seam_radius=2.0)
    without = edge_cost(body, joints, frame, joints, seam_radius=0.0)
    assert with_seams < without


def test_image_edges_bins_follow_the_gradient():
    img = np.zeros((60, 60, 3), np.uint8)
    img[:, 30:] = 200                                 # a vertical step: horizontal gradient, bin 0
    b = image_edges(img, 8, 20, 60)
    on = b[b >= 0]
    assert on.size > 0 and set(np.unique(on)) <= {0, 7}
    img2 = np.ascontiguousarray(img.transpose(1, 0, 2))   # horizontal step: vertical gradient, bin 4
    on2 = image_edges(img2, 8, 20, 60)
    assert set(np.unique(on2[on2 >= 0])) <= {3, 4}
