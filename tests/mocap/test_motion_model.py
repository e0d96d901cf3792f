"""Motion model: posing, encoding, artefacts, the shipped models, held-out reconstruction."""
import numpy as np
import pytest

from keypose_flow.mocap.cycles import sample_phases, warp_times
from keypose_flow.motion_model import (MotionModel, fit_motion_model, load_model,
                                       load_shipped, save_model, train_motion_model)


@pytest.fixture(scope="module", params=["walking", "golf"])
def shipped(request):
    return load_shipped(request.param)


def test_warp_times_hits_key_postures():
    t = warp_times(np.array([10, 40, 110]), np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.3, 0.65, 1.0]))
    np.testing.assert_allclose(t, [10, 40, 75, 110])
    assert len(sample_phases(100, True)) == 100 and sample_phases(5, False)[-1] == 1.0


def test_pose_is_vectorised_and_periodic_for_walking(shipped):
    m = shipped
    rng = np.random.default_rng(0)
    mu = rng.uniform(0, 1, 7)
    a = rng.normal(size=(7, m.n_components)) * m.sigma
    p = m.pose(mu, a)
    assert p.rotations.shape == (7, m.n_bones, 3) and p.root_offset.shape == (7, 3)
    for i in range(7):
        q = m.pose(mu[i:i + 1], a[i])
        np.testing.assert_allclose(q.rotations[0], p.rotations[i], atol=1e-12)
    if m.periodic:
        np.testing.assert_allclose(m.pose(mu + 1.0, a).rotations, p.rotations, atol=1e-9)
        # continuous across the wrap: μ = 1 - ε and μ = 0 give nearly the same pose
        J = m.joints(np.array([0.0, 1.0 - 1e-6]), np.zeros(m.n_components), np.zeros((2, 2)), 0.0)
        assert np.abs(J[0] - J[1]).max() < 1e-4
    else:
        np.testing.assert_allclose(m.pose([1.5], a[0]).rotations, m.pose([1.0], a[0]).rotations)


def test_joints_follow_heading_and_root(shipped):
    m = shipped
    mu = np.linspace(0, 1, 5)
    a = np.zeros(m.n_components)
    J0 = m.joints(mu, a, np.zeros((5, 2)), np.zeros(5))
    th = 0.7
    J1 = m.joints(mu, a, np.tile([2.0, -1.0], (5, 1)), np.full(5, th))
    c, s = np.cos(th), np.sin(th)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(J1, J0 @ R.T + [2.0, -1.0, 0.0], atol=1e-9)
    from keypose_flow.mocap import heading_from_joints
    h = heading_from_joints(m.skeleton, J0)
    h = h if m.periodic else h[:1]  # the golfer's hips turn during the swing; at address it faces +x
    assert np.abs(np.angle(np.exp(1j * h))).max() < np.radians(25)
    M = m.markers(mu, a, np.zeros((5, 2)), np.zeros(5))
    assert M.shape == (5, 15, 3)


def test_walking_stance_foot_does_not_skate():
    m = load_shipped("walking")
    a = np.zeros(m.n_components)
    stride = m.stride_length(a)[0]
    assert 1.2 < stride < 1.8  # metres per cycle of the training walkers
    for foot, start in (("lfoot", 0.0), ("rfoot", 0.5)):  # the right stance spans the cycle's wrap
        mu = start + np.arange(100) / 100
        J = m.joints(mu, a, np.outer(mu * stride, [1.0, 0.0]), 0.0)
        ball = J[:, m.skeleton.index(foot)]
        stance = ball[:, 2] < ball[:, 2].min() + 0.02
        assert 0.3 < stance.mean() < 0.7
        assert np.ptp(ball[stance, 0]) < 0.04  # the planted foot stays put along the walk ...
        assert np.abs(np.diff(ball[stance, 0])).max() < 0.006  # ... and never jumps (cycle closed)
        assert -0.02 < ball[:, 2].min() < 0.05


def test_encode_pose_round_trip_with_all_components():
    """With every component kept, pose(phases, train coefficients) reproduces the training samples."""
    from keypose_flow.mocap.cycles import MotionSample
    from keypose_flow.mocap.rotations import rotvec_to_quat
    rng = np.random.default_rng(3)
    N, B = 16, 31
    base = rng.normal(size=(N, B, 3)) * 0.5
    samples = []
    for i in range(6):
        rv = base + rng.normal(size=(N, B, 3)) * 0.1
        off = np.column_stack([rng.normal(size=(N, 2)) * 0.02, 0.95 + rng.normal(size=N) * 0.01])
        samples.append(MotionSample(f"s{i}", sample_phases(N, True), rotvec_to_quat(rv), off, 0.0,
                                    np.zeros(2), 1.4, 1.1, np.array([0, 100])))
    m = fit_motion_model(samples, "walking", n_components=10)
    assert m.n_components == 5  # 6 samples span 5 dimensions
    for s, a in zip(samples, m.train_coeffs):
        p = m.pose(m.phases, a)
        np.testing.assert_allclose(rotvec_to_quat(p.rotations) * np.sign(np.sum(
            rotvec_to_quat(p.rotations) * s.quats, -1, keepdims=True)), s.quats, atol=1e-9)
        np.testing.assert_allclose(p.root_offset, s.root_offset, atol=1e-12)
        np.testing.assert_allclose(m.project(s), a, atol=1e-9)
    assert np.all(np.diff(m.eigenvalues) <= 0) and m.variance_explained[-1] == pytest.approx(1.0)


def test_artefact_and_file_round_trip(tmp_path, shipped):
    m2 = MotionModel.from_artefact(shipped.to_artefact())
    for k in ("mean_quats", "mean_vector", "components", "eigenvalues", "train_coeffs", "key_phases"):
        np.testing.assert_allclose(getattr(m2, k), getattr(shipped, k), atol=1e-6)
    assert m2.key_names == shipped.key_names and m2.train_names == shipped.train_names
    save_model(shipped, tmp_path / "m.h5")
    m3 = load_model(tmp_path / "m.h5")
    np.testing.assert_allclose(m3.components, shipped.components, atol=1e-7)
    assert m3.skeleton.bone_names == shipped.skeleton.bone_names
    with pytest.raises(FileNotFoundError, match="train-motion"):
        load_model(tmp_path / "missing.h5")


@pytest.mark.shared
@pytest.mark.parametrize("activity", ["walking", "golf"])
def test_retraining_reproduces_the_shipped_models(cmu_dir, activity):
    shipped = load_shipped(activity)
    fresh = train_motion_model(cmu_dir, activity, "train", shipped.n_components, shipped.n_samples)
    assert fresh.train_names == shipped.train_names and fresh.key_names == shipped.key_names
    np.testing.assert_allclose(fresh.key_phases, shipped.key_phases, atol=1e-9)
    np.testing.assert_allclose(fresh.eigenvalues, shipped.eigenvalues, rtol=1e-6)
    np.testing.assert_allclose(fresh.train_coeffs, shipped.train_coeffs, atol=1e-4)
    np.testing.assert_allclose(fresh.components, shipped.components, atol=2e-6)
    np.testing.assert_allclose(fresh.mean_vector, shipped.mean_vector, atol=2e-6)
    np.testing.assert_allclose(np.abs(np.sum(fresh.mean_quats * shipped.mean_quats, -1)), 1.0, atol=1e-6)
    # variance explained by 5 components (reported in docs/mocap.md)
    assert fresh.variance_explained[4] > {"walking": 0.9, "golf": 0.9}[activity]


@pytest.mark.shared
def test_stage_reads_the_split_and_returns_a_model(cmu_dir):
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.motion_model.pca import Params, PCAMotionModel
    st = PCAMotionModel()
    p = Params(activity="golf", mocap_dir=str(cmu_dir), components=3, samples_per_cycle=40)
    files = st.source_files(p)
    assert any(f.endswith("64_01.amc") for f in files) and not any(f.endswith("64_08.amc") for f in files)
    out = st.run({}, p, Context("mm"))["motion_model"]
    m = MotionModel.from_artefact(out)
    assert m.n_components == 3 and m.n_samples == 40 and m.key_names == ("address", "top", "finish")
    assert 0.3 < m.key_phases[1] < 0.6


def test_stage_uses_the_shipped_model_without_mocap(tmp_path):
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.motion_model.pca import Params, PCAMotionModel
    st = PCAMotionModel()
    p = Params(activity="walking", mocap_dir=str(tmp_path / "nothing"), components=3)
    assert st.source_files(p)[0].endswith("walking.h5")
    ctx = Context("mm")
    m = MotionModel.from_artefact(st.run({}, p, ctx)["motion_model"])
    assert m.n_components == 3 and [d.code for d in ctx.diagnostics] == ["shipped_model"]
    np.testing.assert_allclose(m.components, load_shipped("walking").components[:3])
    with pytest.raises(ValueError, match="shipped walking model"):
        st.run({}, Params(activity="walking", mocap_dir=str(tmp_path), components=8), Context("x"))
    with pytest.raises(FileNotFoundError, match="splits.yaml"):
        st.source_files(Params(mocap_dir=str(tmp_path), shipped="never"))
