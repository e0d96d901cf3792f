"""Reduced parameters of one refinement window (the paper's state vectors).

**Walking** — ``x = (μc, α_1..α_m, X_s, Y_s, θ_s, X_e, Y_e, θ_e)`` over frames ``t_0..t_1`` (two
consecutive detections):

* phase ``μ(t) = μc + r (t - t_c)`` (mod 1) with ``t_c`` the window's centre frame and the rate ``r``
  (cycles per frame) fixed by the initialisation: μc moves the whole window along the cycle;
* α constant over the window;
* the root's ground position a cubic Hermite spline from ``(X_s, Y_s)`` to ``(X_e, Y_e)`` whose end
  tangents are those of the initial trajectory expressed in the frame of the chord (start -> end):
  moving the end points moves, turns and stretches the path but keeps its bend, so the path is set
  by its end states;
* the heading linear in time from ``θ_s`` to ``θ_e``, independent of the path: the term λ Σ φ² of
  Eq. 16 (φ = heading − direction of the path's tangent) is what ties facing to moving.

**Golf** — ``x = (α_1..α_m, δθ, δX, δY)``: the phase stays as initialised, α is constant over the
swing, the whole swing turns about the vertical axis by δθ, and the root — fixed over the swing —
may shift on the ground by (δX, δY). The paper's golf state is (α, δθ); the shift is our addition:
detections place the golfer only to about 10 cm, and with the root pinned there the image term
pulls α and δθ into compensating the position, which raised the marker error in our measurements
(docs/refine.md). ``GolfParametrisation(..., shift=False)`` gives the paper's state.

**Body scale.** Both take ``body_scale`` (1.0: the standard body), the person's size as a fixed
factor of the window (estimated before the refiner, :mod:`keypose_flow.placement`); ``decode`` passes
it on in :attr:`WindowMotion.body_scale`, and the objective poses and renders the body at that size
(:func:`keypose_flow.refine.poses.scale_about_ground`, radii times the factor).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .initialize import wrap_angle
from .poses import check_body_scale

__all__ = ["WindowMotion", "WalkingLayout", "GolfLayout", "WalkingParametrisation", "GolfParametrisation"]


@dataclass(frozen=True)
class WalkingLayout:
    """Where each group sits in a walking window's parameter vector ``(μc, α_1..α_m, X_s, Y_s, θ_s, X_e,
    Y_e, θ_e)``: slices to index it with (``x[layout.start]`` is the start state ``(X_s, Y_s, θ_s)``)."""

    m: int

    @property
    def size(self) -> int:
        """m + 7."""
        return self.m + 7

    @property
    def phase(self) -> int:
        """Index of μc."""
        return 0

    @property
    def alpha(self) -> slice:
        return slice(1, 1 + self.m)

    @property
    def start(self) -> slice:
        """The start state (X_s, Y_s, θ_s): metres, metres, radians."""
        return slice(1 + self.m, 4 + self.m)

    @property
    def end(self) -> slice:
        """The end state (X_e, Y_e, θ_e)."""
        return slice(4 + self.m, 7 + self.m)

    @property
    def start_xy(self) -> slice:
        return slice(1 + self.m, 3 + self.m)

    @property
    def start_heading(self) -> int:
        return 3 + self.m

    @property
    def end_xy(self) -> slice:
        return slice(4 + self.m, 6 + self.m)

    @property
    def end_heading(self) -> int:
        return 6 + self.m


@dataclass(frozen=True)
class GolfLayout:
    """Where each group sits in a golf window's parameter vector ``(α_1..α_m, δθ[, δX, δY])``."""

    m: int
    shift: bool = True

    @property
    def size(self) -> int:
        return self.m + (3 if self.shift else 1)

    @property
    def alpha(self) -> slice:
        return slice(0, self.m)

    @property
    def rotation(self) -> int:
        """Index of δθ, radians."""
        return self.m

    @property
    def offset(self) -> slice:
        """(δX, δY), metres (empty without the shift)."""
        return slice(self.m + 1, self.m + 3) if self.shift else slice(self.m + 1, self.m + 1)


@dataclass
class WindowMotion:
    """Decoded per-frame motion of a window of n frames.

    Attributes
    ----------
    phase : ndarray of shape (n,)
    alpha : ndarray of shape (n, m)
    root_xy : ndarray of shape (n, 2)
        Metres.
    heading : ndarray of shape (n,)
        Radians.
    facing_error : ndarray of shape (n,)
        φ, wrapped angle between heading and moving direction (zeros for golf), radians.
    body_scale : float
        Size of the body / the standard body's (1.0: the standard body), the same for every frame.
    """

    phase: np.ndarray
    alpha: np.ndarray
    root_xy: np.ndarray
    heading: np.ndarray
    facing_error: np.ndarray
    body_scale: float = 1.0


class WalkingParametrisation:
    """Walking window parameters (see module doc).

    Parameters
    ----------
    phase, alpha, root_xy, heading : ndarrays of shape (n,), (n, m), (n, 2), (n,)
        The initial motion over the window's frames ``t_0..t_1`` (inclusive).
    body_scale : float
        The person's size / the standard body's, fixed over the window (see the module doc).
    """

    kind = "walking"

    def __init__(self, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                 body_scale: float = 1.0):
        self.body_scale = check_body_scale(body_scale, "WalkingParametrisation")
        phase = np.asarray(phase, float)
        n = len(phase)
        if n < 2:
            raise ValueError("WalkingParametrisation: a window needs at least two frames")
        self.n = n
        self.m = np.asarray(alpha).shape[1]
        self.layout = WalkingLayout(self.m)
        s = np.arange(n) / (n - 1)
        self.s = s
        self.tc = 0.5 * (n - 1)
        unwrapped = np.unwrap(2 * np.pi * phase) / (2 * np.pi)
        self.rate = float((unwrapped[-1] - unwrapped[0]) / (n - 1))
        mu_c = float(np.mod(unwrapped[0] + self.rate * self.tc, 1.0))
        xy = np.asarray(root_xy, float)
        head = np.unwrap(np.asarray(heading, float))
        # end tangents of the initial path, metres per window (d xy / d s)
        self.m_start = (xy[1] - xy[0]) * (n - 1) if n == 2 else \
            (-3 * xy[0] + 4 * xy[1] - xy[2]) / 2 * (n - 1)
        self.m_end = (xy[-1] - xy[-2]) * (n - 1) if n == 2 else \
            (3 * xy[-1] - 4 * xy[-2] + xy[-3]) / 2 * (n - 1)
        # the tangents in the chord's frame: m = a * chord + b * perp(chord)
        chord = xy[-1] - xy[0]
        c2 = float(chord @ chord)
        self._chord_frame = c2 > 1e-6
        if self._chord_frame:
            perp = np.array([-chord[1], chord[0]])
            self._t_start = np.array([self.m_start @ chord, self.m_start @ perp]) / c2
            self._t_end = np.array([self.m_end @ chord, self.m_end @ perp]) / c2
        # Hermite basis and its derivative
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        self._H = np.stack([h00, h10, h01, h11], axis=1)
        d00, d10 = 6 * s ** 2 - 6 * s, 3 * s ** 2 - 4 * s + 1
        d01, d11 = -6 * s ** 2 + 6 * s, 3 * s ** 2 - 2 * s
        self._dH = np.stack([d00, d10, d01, d11], axis=1)
        self.x0 = np.concatenate([[mu_c], np.asarray(alpha, float).mean(axis=0),
                                  [xy[0, 0], xy[0, 1], head[0], xy[-1, 0], xy[-1, 1], head[-1]]])

    @property
    def size(self) -> int:
        """Number of parameters, m + 7."""
        return self.layout.size

    def names(self) -> list[str]:
        return (["mu_c"] + [f"alpha_{i + 1}" for i in range(self.m)]
                + ["x_start", "y_start", "heading_start", "x_end", "y_end", "heading_end"])

    def alpha_of(self, x: np.ndarray) -> np.ndarray:
        """α (m,) of a parameter vector."""
        return x[self.layout.alpha]

    def scale(self, eigenvalues: np.ndarray, phase: float = 0.02, alpha: float = 0.5,
              position: float = 0.08, heading: float = 0.15) -> np.ndarray:
        """Typical step per parameter: phase (cycles), α in units of sqrt(eigenvalue), metres, radians."""
        return np.concatenate([[phase], alpha * np.sqrt(np.asarray(eigenvalues, float)),
                               [position, position, heading] * 2])

    def state_sigma(self, position: float = 0.1, heading: float = 0.35) -> np.ndarray:
        """Standard deviation (m + 7,) of the detections' root states (inf: unconstrained): the
        end states are measurements of the detector, metres and radians."""
        return np.concatenate([[np.inf], np.full(self.m, np.inf), [position, position, heading] * 2])

    def decode(self, x: np.ndarray) -> WindowMotion:
        """Per-frame motion of a parameter vector ``x (m + 7,)``."""
        x = np.asarray(x, float)
        L = self.layout
        mu = np.mod(x[L.phase] + self.rate * (np.arange(self.n) - self.tc), 1.0)
        alpha = np.broadcast_to(x[L.alpha], (self.n, self.m))
        ps, th_s, pe, th_e = x[L.start_xy], x[L.start_heading], x[L.end_xy], x[L.end_heading]
        if self._chord_frame:
            c = pe - ps
            cp = np.array([-c[1], c[0]])
            m_s = self._t_start[0] * c + self._t_start[1] * cp
            m_e = self._t_end[0] * c + self._t_end[1] * cp
        else:
            m_s, m_e = self.m_start, self.m_end
        ctrl = np.stack([ps, m_s, pe, m_e])                          # (4, 2)
        xy = self._H @ ctrl
        vel = self._dH @ ctrl
        head = th_s + self.s * (th_e - th_s)
        move = np.arctan2(vel[:, 1], vel[:, 0])
        speed = np.hypot(vel[:, 0], vel[:, 1])
        phi = np.where(speed > 1e-6, wrap_angle(head - move), 0.0)
        return WindowMotion(phase=mu, alpha=alpha, root_xy=xy, heading=head, facing_error=phi,
                            body_scale=self.body_scale)


class GolfParametrisation:
    """Golf swing parameters ``(α_1..α_m, δθ[, δX, δY])`` (see module doc); ``body_scale`` as for
    :class:`WalkingParametrisation`."""

    kind = "golf"

    def __init__(self, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray, heading: np.ndarray,
                 shift: bool = True, body_scale: float = 1.0):
        self.body_scale = check_body_scale(body_scale, "GolfParametrisation")
        self.phase = np.asarray(phase, float)
        self.n = len(self.phase)
        self.m = np.asarray(alpha).shape[1]
        self.root_xy = np.asarray(root_xy, float)
        self.heading = np.asarray(heading, float)
        self.shift = bool(shift)
        self.layout = GolfLayout(self.m, self.shift)
        self.x0 = np.concatenate([np.asarray(alpha, float).mean(axis=0), [0.0] * (3 if shift else 1)])

    @property
    def size(self) -> int:
        return self.layout.size

    def names(self) -> list[str]:
        return ([f"alpha_{i + 1}" for i in range(self.m)] + ["rotation_z"]
                + (["shift_x", "shift_y"] if self.shift else []))

    def alpha_of(self, x: np.ndarray) -> np.ndarray:
        return x[self.layout.alpha]

    def scale(self, eigenvalues: np.ndarray, alpha: float = 0.5, heading: float = 0.1,
              position: float = 0.05, **_) -> np.ndarray:
        """Typical step per parameter: α in units of sqrt(eigenvalue), radians, metres."""
        return np.concatenate([alpha * np.sqrt(np.asarray(eigenvalues, float)), [heading]]
                              + ([[position, position]] if self.shift else []))

    def state_sigma(self, position: float = 0.1, heading: float = 0.35) -> np.ndarray:
        """Standard deviation of the root state parameters (inf for α): metres and radians."""
        return np.concatenate([np.full(self.m, np.inf), [heading]]
                              + ([[position, position]] if self.shift else []))

    def decode(self, x: np.ndarray) -> WindowMotion:
        """Per-frame motion of a parameter vector."""
        x = np.asarray(x, float)
        L = self.layout
        xy = self.root_xy + x[L.offset] if self.shift else self.root_xy
        return WindowMotion(phase=self.phase, alpha=np.broadcast_to(x[L.alpha], (self.n, self.m)),
                            root_xy=xy, heading=self.heading + x[L.rotation],
                            facing_error=np.zeros(self.n), body_scale=self.body_scale)
