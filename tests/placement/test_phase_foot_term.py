"""PhaseFootTerm: the phase-following foot term equals the FootContactTerm it used to build per call."""
import numpy as np
import pytest

from keypose_flow.feet import FootContactTerm, PhaseFootTerm
from keypose_flow.mocap.standard import standard_skeleton


def _built_per_call(term: PhaseFootTerm, joints: np.ndarray, phase: np.ndarray) -> float:
    """The former ``PhaseFootTerm.__call__``: a FootContactTerm built from the phase's labels."""
    return FootContactTerm.from_sigmas(term.skeleton, term.labels(phase), term.fps,
                                       sigma_height=term.sigma_height, sigma_speed=term.sigma_speed,
                                       clearance=term.clearance, previous=term.previous)(joints)


@pytest.mark.parametrize("with_previous", [False, True])
@pytest.mark.parametrize("fps", [25.0, 30.0])
def test_phase_foot_term_equals_the_term_built_per_call(with_previous, fps):
    rng = np.random.default_rng(3)
    sk = standard_skeleton()
    table = rng.random((50, 2, 2)) < 0.55
    T = 40
    previous = (rng.normal(size=(sk.n_bones, 3)), 0.37) if with_previous else None
    term = PhaseFootTerm(sk, table, fps, 0.02, 0.05, previous=previous, clearance=(0.07, 0.035))
    for _ in range(20):
        J = rng.normal(scale=0.3, size=(T, sk.n_bones, 3))
        phase = np.cumsum(rng.uniform(0.0, 0.05, T)) + rng.uniform(-1, 1)
        v = term(J, phase)
        assert v == _built_per_call(term, J, phase)          # bit for bit
        assert v > 0


def test_phase_foot_term_previous_point_pays_for_its_displacement():
    sk = standard_skeleton()
    table = np.ones((10, 2, 2), bool)                          # every point planted at every phase
    J = np.zeros((3, sk.n_bones, 3))
    J[..., 2] = 0.0
    clearance = (0.0, 0.0)
    prev = J[0].copy()
    term0 = PhaseFootTerm(sk, table, 25.0, 0.02, 0.05, previous=(prev, 0.1), clearance=clearance)
    assert term0(J, np.full(3, 0.2)) == 0.0
    moved = prev.copy()
    moved[:, 0] += 0.01                                       # the previous frame's feet 1 cm along x
    term1 = PhaseFootTerm(sk, table, 25.0, 0.02, 0.05, previous=(moved, 0.1), clearance=clearance)
    # 4 planted points, each 1 cm off: ws * 4 * 1e-4 with ws = 0.5 / (0.05 / 25)^2 at 25 frames/s
    assert term1(J, np.full(3, 0.2)) == pytest.approx(0.5 / (0.05 / 25) ** 2 * 4e-4)


def test_phase_foot_term_rejects_misshapen_joints():
    sk = standard_skeleton()
    term = PhaseFootTerm(sk, np.zeros((10, 2, 2), bool), 25.0, 0.02, 0.05)
    with pytest.raises(ValueError, match="PhaseFootTerm"):
        term(np.zeros((4, sk.n_bones, 3)), np.zeros(5))
    with pytest.raises(ValueError, match="fps"):
        PhaseFootTerm(sk, np.zeros((10, 2, 2), bool), 0.0, 0.02, 0.05)
