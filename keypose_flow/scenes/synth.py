"""The synthetic scene generator: motion -> placement on a ground path -> cameras -> world -> frames.

``synthesize(SynthConfig(...))`` returns a :class:`SynthScene` whose ``artefact()`` is the ``scene``
artefact (docs/ARCHITECTURE.md) with its ``groundtruth`` group, and ``write(dir)`` a scene bundle.

Drivers
-------
``trial``
    A CMU trial (ASF + AMC from the mocap folder), levelled, resampled from 120 frames/s to the video's
    fps by slerp; a walk is lengthened by looping its gait cycles (cut at matching phases, blended) and
    bent along the ground path; the body has the subject's own bone lengths.
``model``
    The shipped PCA motion model (``keypose_flow.motion_model.load_shipped``) with the coefficients of
    one training sample, on the model's skeleton with proportions changed (legs, arms and torso scaled
    by different factors). Needs no ``../shared``.

Per frame: the world (rendered once for a static camera; streaked by the camera's image motion for a
moving one), the person's shadow, the person (and a golf club) with a depth test, the lighting gain,
then blur, noise and JPEG; the background-only ground truth is the same frame without the person and
its shadow, with the lighting and the blur but without noise and JPEG.

Randomness: one ``numpy.random.SeedSequence(seed)`` is split into independent streams (world,
clothes, camera, lighting, noise, motion), so the same configuration and seed give the same bytes.
"""
from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..camera import Camera, apply_homography, ground_homography, normalize_homography
from ..mocap import (MARKER_NAMES, forward_kinematics, heading_from_joints, level_trial, load_trial,
                     markers_from_joints)
from ..mocap.keyposes import find_keyposes
from ..mocap.rotations import rot_z
from ..mocap.skeleton import Skeleton
from ..params import out_of_bounds, param
from ..render.zbuffer import Primitives, render_primitives
from .bundle import write_bundle
from .camera_paths import CAMERA_MODES, camera_track
from .effects import Effects, apply_effects, blur
from .paths import (PATH_KINDS, bend_to_path, find_loop, loop_motion, make_path, resample_motion,
                    rigid_place, root_rotvec)
from .synth_body import LR_CLOTHING, SynthBody, scale_body_motion, synth_body
from .world import apply_gain, box_faces, build_world, lighting_drift, place_clutter, render_world

__all__ = ["SynthConfig", "SynthScene", "Motion", "synthesize", "default_mocap_dir", "repository_path",
           "trial_paths",
           "TRAINING_DISTRACTORS"]

log = logging.getLogger(__name__)

#: training trials whose poses dress the static distractor people (never the test trials)
TRAINING_DISTRACTORS = {"walking": ("07_01", "16_15", "35_01"), "golf": ("64_01", "64_02")}
DEFAULT_TRIAL = {"walking": "07_03", "golf": "64_08"}


def default_mocap_dir() -> Path:
    """``../shared/mocap/cmu`` relative to the repository root."""
    return Path(__file__).resolve().parents[2].parent / "shared" / "mocap" / "cmu"


def repository_path(path: str | Path) -> Path:
    """Absolute path of a user-given path: relative paths are taken from the current folder when they
    exist there, else from the repository root (where ``../shared`` lives)."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p.resolve()
    return (Path(__file__).resolve().parents[2] / p).resolve()


def trial_paths(mocap_dir: str | Path, trial: str) -> tuple[Path, Path, str]:
    """AMC and ASF paths and the activity folder of a CMU trial name such as ``"07_03"``.

    Raises
    ------
    FileNotFoundError
        Naming the folders searched.
    """
    root = Path(mocap_dir)
    subject = trial.split("_")[0]
    for act in ("walking", "golf"):
        amc = root / act / f"{trial}.amc"
        asf = root / act / f"{subject}.asf"
        if amc.is_file() and asf.is_file():
            return amc, asf, act
    raise FileNotFoundError(f"trial {trial!r}: no {trial}.amc with {subject}.asf under {root}/walking "
                            f"or {root}/golf; pass the CMU folder (mocap parameter / --mocap)")


@dataclass
class SynthConfig:
    """Everything that defines a synthetic scene (see docs/scenes.md for the defaults' rationale).

    Lengths in metres, angles in radians, times in seconds; severities in [0, 1].
    """

    activity: str = param("walking", "walking or golf", choices=("walking", "golf"))
    driver: str = param("trial", "motion from a CMU trial (needs the mocap folder) or the shipped PCA model "
                                 "(no data needed)", choices=("trial", "model"))
    trial: str = param("", "CMU trial for driver 'trial' (default 07_03 walking, 64_08 golf: test split)")
    mocap_dir: str = param("", "CMU folder (empty: ../shared/mocap/cmu beside the repository; relative: to "
                               "the current folder, else to the repository root)")
    model_sample: int = param(0, "training sample whose coefficients drive the model (driver 'model')", low=0)
    n_frames: int = param(0, "frames (0: 250 walking, the whole swing golf)", low=0)
    fps: float = param(25.0, "frames per second", low=0, low_open=True)
    width: int = param(320, "image width, pixels", low=64)
    height: int = param(240, "image height, pixels", low=48)
    path: str = param("circle", "ground path of the walk", choices=PATH_KINDS)
    radius: float = param(5.0, "circle radius, m", low=0, low_open=True)
    amplitude: float = param(1.5, "S-curve amplitude, m", low=0)
    wavelength: float = param(12.0, "S-curve wavelength, m", low=0, low_open=True)
    camera: str = param("", "static, pan, follow or handheld (empty: follow walking, static golf)",
                        choices=("",) + tuple(CAMERA_MODES))
    distance: float = param(0.0, "camera distance, m (0: 7 walking, 5 golf)", low=0)
    cam_height: float = param(2.0, "camera height, m")
    azimuth: float = param(float("nan"), "camera direction, rad (nan: walker's right / golfer's front)")
    wobble: float = param(-1.0, "hand-held wobble 0..1 (-1: the camera mode's default)", low=-1, high=1)
    person_px: float = param(90.0, "person height in pixels at the mean distance", low=0, low_open=True)
    n_boxes: int = param(6, "boxes and crates", low=0)
    n_walls: int = param(3, "wall segments", low=0)
    n_distractors: int = param(3, "static people standing in the scene", low=0)
    lighting: float = param(0.5, "lighting drift 0..1", low=0, high=1)
    shadow: float = param(0.35, "shadow strength 0..1", low=0, high=1)
    noise: float = param(0.25, "sensor noise severity 0..1", low=0, high=1)
    blur: float = param(0.3, "blur severity 0..1", low=0, high=1)
    jpeg: float = param(0.25, "JPEG compression severity 0..1", low=0, high=1)
    motion_blur: float = param(0.5, "exposure as a fraction of the frame time: moving cameras streak the "
                                    "world by their image motion (0: off)", low=0)
    club: bool = param(True, "golf: the golfer holds a club (drawn and in the mask, not in person_box)")
    seed: int = param(0, "seed of every random choice (same seed, same frames)")
    name: str = param("", "scene name (default from the settings)")
    # the stress world (benchmarks/stress.py): camera, clothing, body and shading options; the defaults
    # leave every scene byte for byte as it was
    orbit_rate: float = param(float("nan"), "camera 'orbit': azimuth rate, rad/s (nan: 0.35)")
    lr_clothing: str = param("same", "left and right limbs in the same garments, or the left ones in their "
                                     "own colours (an ablation)", choices=LR_CLOTHING)
    body_scale: float = param(1.0, "stature factor of the person's skeleton (bones and root track)", low=0,
                              low_open=True)
    leg_scale: float = param(1.0, "extra factor of the leg bones (and of the stride)", low=0, low_open=True)
    arm_scale: float = param(1.0, "extra factor of the arm bones", low=0, low_open=True)
    girth: float = param(0.0, "radius factor of the body's parts (0: random 0.92-1.12 per seed)", low=0)
    ambient: float = param(0.45, "person shading: texture * (ambient + diffuse * max(0, n.l))", low=0)
    diffuse: float = param(0.65, "person shading: the directional light's weight", low=0)

    def resolved(self) -> "SynthConfig":
        """A copy with the activity-dependent defaults filled in (and validated)."""
        c = SynthConfig(**asdict(self))
        bad = out_of_bounds(c)
        if bad:
            raise ValueError(f"SynthConfig: {'; '.join(bad)}")
        if c.activity not in ("walking", "golf"):
            raise ValueError(f"SynthConfig.activity must be 'walking' or 'golf', got {c.activity!r}")
        if c.driver not in ("trial", "model"):
            raise ValueError(f"SynthConfig.driver must be 'trial' or 'model', got {c.driver!r}")
        if c.path not in PATH_KINDS:
            raise ValueError(f"SynthConfig.path must be one of {PATH_KINDS}, got {c.path!r}")
        golf = c.activity == "golf"
        c.trial = c.trial or DEFAULT_TRIAL[c.activity]
        c.mocap_dir = str(repository_path(c.mocap_dir)) if c.mocap_dir else str(default_mocap_dir())
        c.camera = c.camera or ("static" if golf else "follow")
        if c.camera not in CAMERA_MODES:
            raise ValueError(f"SynthConfig.camera must be one of {CAMERA_MODES}, got {c.camera!r}")
        c.distance = c.distance or (5.0 if golf else 7.0)
        if np.isnan(c.azimuth):
            c.azimuth = 0.0 if golf else -np.pi / 2
        if c.n_frames <= 0:
            c.n_frames = 0 if golf else 250
        c.name = c.name or f"synth_{c.activity}_{c.driver}_{c.trial if c.driver == 'trial' else 'model'}_s{c.seed}"
        for k in ("lighting", "shadow", "noise", "blur", "jpeg"):
            v = getattr(c, k)
            if not 0 <= v <= 1:
                raise ValueError(f"SynthConfig.{k} must lie in [0, 1], got {v}")
        if c.wobble > 1:
            raise ValueError(f"SynthConfig.wobble must lie in [0, 1] (or -1 for the default), got {c.wobble}")
        if c.lr_clothing not in LR_CLOTHING:
            raise ValueError(f"SynthConfig.lr_clothing must be one of {LR_CLOTHING}, got {c.lr_clothing!r}")
        if c.width < 64 or c.height < 48:
            raise ValueError(f"SynthConfig: image {c.width}x{c.height} is too small (>= 64x48)")
        return c


@dataclass
class Motion:
    """A placed motion at the video's frame rate.

    Attributes
    ----------
    skeleton : Skeleton
    joints : ndarray of shape (T, B, 3)
        World metres, z up, feet on z = 0.
    root_rot : ndarray of shape (T, 3, 3)
        World rotation of the root.
    source : str
        Trial name, or ``"model:<activity>:<sample>"``.
    key_frames : ndarray of shape (K,), int
    key_names : tuple of str
    """

    skeleton: Skeleton
    joints: np.ndarray
    root_rot: np.ndarray
    source: str
    key_frames: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    key_names: tuple = ()


# --------------------------------------------------------------------------------------------- motion

def _trial_motion(cfg: SynthConfig, path) -> Motion:
    amc, asf, act = trial_paths(cfg.mocap_dir, cfg.trial)
    trial, _ = level_trial(load_trial(amc, asf))
    sk = trial.skeleton
    rp, rot = resample_motion(trial.root_pos, trial.rotations, trial.fps, cfg.fps)
    J, W = forward_kinematics(sk, rp, rot)
    Rr = W[:, 0]
    if cfg.activity == "walking":
        head = heading_from_joints(sk, J)
        blend = max(2, int(round(0.12 * cfg.fps)))
        a, b, cost = find_loop(J, np.unwrap(head), int(0.8 * cfg.fps), blend)
        kp = find_keyposes("walking", sk, J, cfg.fps)
        cyc = float(np.median(np.diff(kp.frames))) if len(kp.frames) >= 2 else float(b - a)
        log.info("trial %s: loop frames %d-%d (pose distance %.3f), gait cycle %.1f frames",
                 cfg.trial, a, b, cost, cyc)
        lm = loop_motion(J, Rr, np.unwrap(head), cfg.n_frames, (a, b), blend)
        J, Rr, _ = bend_to_path(lm.joints, lm.root_rot, path, cyc)
    else:
        if cfg.n_frames > len(J):   # a longer scene: the golfer stands still at address first
            pad = cfg.n_frames - len(J)
            J = np.concatenate([np.repeat(J[:1], pad, axis=0), J])
            Rr = np.concatenate([np.repeat(Rr[:1], pad, axis=0), Rr])
        elif cfg.n_frames > 0:
            J, Rr = J[:cfg.n_frames], Rr[:cfg.n_frames]
        head = heading_from_joints(sk, J)
        J, Rr = rigid_place(J, Rr, float(np.median(head[: max(1, int(cfg.fps))])), 0.0, np.zeros(2))
    return Motion(sk, J, Rr, cfg.trial)


def _scaled_skeleton(sk: Skeleton, rng: np.random.Generator) -> tuple[Skeleton, dict]:
    """Proportions unlike the standard skeleton: legs, arms, torso and neck scaled independently."""
    f = {"legs": rng.uniform(1.04, 1.10), "arms": rng.uniform(0.90, 0.96),
         "torso": rng.uniform(0.94, 1.0), "neck": rng.uniform(1.05, 1.15)}
    groups = {"legs": ("lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rhipjoint", "rfemur",
                       "rtibia", "rfoot", "rtoes"),
              "arms": ("lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb", "rhumerus",
                       "rradius", "rwrist", "rhand", "rfingers", "rthumb"),
              "torso": ("lowerback", "upperback", "thorax", "lclavicle", "rclavicle"),
              "neck": ("lowerneck", "upperneck", "head")}
    off = sk.offsets.copy()
    for g, names in groups.items():
        for n in names:
            off[sk.index(n)] *= f[g]
    return Skeleton(sk.bone_names, sk.parents, off, sk.axis_frame, sk.dofs, sk.limits,
                    sk.name + "_synth"), f


def _model_motion(cfg: SynthConfig, path, rng: np.random.Generator, model=None) -> Motion:
    """Motion from the PCA model with one training sample's coefficients on a re-proportioned
    skeleton; walking advances by the model's stride per cycle along the ground path."""
    if model is None:
        from ..motion_model import load_shipped  # the shipped model (keypose_flow/data/models)
        model = load_shipped(cfg.activity)
    coeffs = np.asarray(model.train_coeffs)
    if not 0 <= cfg.model_sample < len(coeffs):
        raise ValueError(f"model_sample {cfg.model_sample} out of range: the {cfg.activity} model "
                         f"has {len(coeffs)} training samples")
    alpha = coeffs[cfg.model_sample]
    sk, factors = _scaled_skeleton(model.skeleton, rng)
    leg = factors["legs"]
    dur = float(np.asarray(model.cycle_duration(alpha)).reshape(-1)[0])
    if cfg.activity == "walking":
        T = cfg.n_frames
        t = np.arange(T) / cfg.fps
        cyc = t / dur
        mu = cyc % 1.0
        stride = float(np.asarray(model.stride_length(alpha)).reshape(-1)[0]) * leg
        s = stride * cyc
        xy, hd = path.point(s), path.heading(s)
        # key postures: every crossing of a key phase
        frames, names = [], []
        for kname, kph in zip(model.key_names, np.asarray(model.key_phases, float)):
            n_cross = np.floor(cyc - kph)
            f = np.nonzero(np.diff(n_cross) > 0)[0] + 1
            frames += f.tolist()
            names += [str(kname)] * len(f)
    else:
        hold = int(round(0.6 * cfg.fps))
        n_swing = max(int(round(dur * cfg.fps)), 10)
        T = cfg.n_frames if cfg.n_frames > 0 else n_swing + 2 * hold
        mu = np.clip((np.arange(T) - hold) / max(n_swing - 1, 1), 0.0, 1.0)
        xy, hd = np.zeros((T, 2)), np.zeros(T)
        frames, names = [], []
        for kname, kph in zip(model.key_names, np.asarray(model.key_phases, float)):
            frames.append(int(np.clip(hold + round(kph * (n_swing - 1)), 0, T - 1)))
            names.append(str(kname))
    pose = model.pose(mu, alpha)
    pose.root_offset[:, 2] *= leg          # longer legs lift the root
    root, rot = model.place(pose, xy, hd)
    J, W = forward_kinematics(sk, root, rot)
    order = np.argsort(frames, kind="stable")
    return Motion(sk, J, W[:, 0], f"model:{cfg.activity}:{cfg.model_sample}",
                  np.asarray(frames, int)[order], tuple(np.asarray(names, dtype=str)[order].tolist()))


def _ground_feet(body: SynthBody, motion: Motion) -> None:
    """Shift the motion vertically so that the soles touch z = 0.

    The reference is the median over frames of the per-frame lowest surface point: in a walk that is
    the planted foot in every frame, and in a golf swing the planted feet. A low percentile would follow
    outliers instead: CMU golf toes dip 8 cm below the floor as the front foot rolls at the finish
    (64_08), which lifted the whole golfer about 8 cm off the ground."""
    low = body.foot_clearance(motion.joints)
    dz = float(np.median(low))
    motion.joints = motion.joints - np.array([0.0, 0.0, dz])


def _distractor_poses(cfg: SynthConfig, rng: np.random.Generator, n: int
                      ) -> list[tuple[Skeleton, np.ndarray]]:
    """Up to n static poses (skeleton, joints (B, 3) at the origin, heading 0) at random frames of the
    activity's training trials; trials missing from the mocap folder are skipped (the caller fills
    the rest from the scene's own motion)."""
    out = []
    names = TRAINING_DISTRACTORS[cfg.activity]
    for i in range(max(n, 0)):
        try:
            amc, asf, _ = trial_paths(cfg.mocap_dir, names[i % len(names)])
        except FileNotFoundError:
            continue
        tr = load_trial(amc, asf)
        f = int(rng.integers(0, tr.n_frames))
        J, _ = forward_kinematics(tr.skeleton, tr.root_pos[f:f + 1], tr.rotations[f:f + 1])
        h = heading_from_joints(tr.skeleton, J)[0]
        J = (J[0] - np.array([J[0, 0, 0], J[0, 0, 1], 0.0])) @ rot_z(np.asarray(-h)).T
        out.append((tr.skeleton, J))
    return out


def _model_distractor_poses(cfg: SynthConfig, rng: np.random.Generator, n: int
                            ) -> list[tuple[Skeleton, np.ndarray]]:
    """n static poses from the shipped model: random training samples at random phases, each on its
    own re-proportioned skeleton (joints (B, 3) at the origin, heading 0)."""
    if n <= 0:
        return []
    from ..motion_model import load_shipped
    model = load_shipped(cfg.activity)
    coeffs = np.asarray(model.train_coeffs)
    out = []
    for _ in range(n):
        sk, _ = _scaled_skeleton(model.skeleton, rng)
        alpha = coeffs[int(rng.integers(0, len(coeffs)))]
        J = model.joints(np.array([rng.uniform()]), alpha, np.zeros(2), 0.0, skeleton=sk)[0]
        h = heading_from_joints(sk, J[None])[0]
        out.append((sk, (J - np.array([J[0, 0], J[0, 1], 0.0])) @ rot_z(np.asarray(-h)).T))
    return out


# ---------------------------------------------------------------------------------------------- scene

@dataclass
class SynthScene:
    """A rendered synthetic scene (see :func:`synthesize`)."""

    config: SynthConfig
    frames: np.ndarray
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    static_camera: bool
    groundtruth: dict[str, Any]
    ground_image_points: np.ndarray
    ground_points: np.ndarray

    def artefact(self) -> dict[str, Any]:
        """The ``scene`` artefact (docs/ARCHITECTURE.md), ground truth included."""
        H = self.groundtruth["H_ground"][0]
        return {"frames": self.frames, "fps": float(self.config.fps), "width": int(self.frames.shape[2]),
                "height": int(self.frames.shape[1]), "K": self.K.copy(), "ref_frame": 0,
                "H_ground_ref": H.copy(), "static_camera": bool(self.static_camera),
                "name": self.config.name, "groundtruth": dict(self.groundtruth)}

    def write(self, folder: str | Path, video_format: str = "png") -> Path:
        """Write the scene as a bundle (frames/, camera.yaml, groundtruth.h5, synth.yaml)."""
        folder = Path(folder)
        write_bundle(folder, self.frames, self.config.fps, self.K, name=self.config.name,
                     static_camera=self.static_camera, ref_frame=0,
                     image_points=self.ground_image_points, ground_points=self.ground_points,
                     R=self.R, t=self.t, groundtruth=self.groundtruth, video_format=video_format)
        cfg = asdict(self.config)
        cfg["mocap_dir"] = "<mocap>"  # keep the bytes independent of where the data lives
        (folder / "synth.yaml").write_text(yaml.safe_dump(cfg, sort_keys=True))
        return folder


def _ground_reference_points(cam: Camera, centre_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nine ground points in view of the reference frame, on a grid around the person."""
    best = None
    for half in (3.0, 2.0, 1.5, 1.0, 0.6):
        g = np.array([[i, j] for j in (-half, 0, half) for i in (-half, 0, half)]) + centre_xy
        uv, z = cam.project(np.c_[g, np.zeros(len(g))])
        ok = (z > 0.1) & (uv[:, 0] > 4) & (uv[:, 0] < cam.width - 5) & (uv[:, 1] > 4) & (uv[:, 1] < cam.height - 5)
        if ok.sum() >= 6:
            best = (uv[ok], g[ok])
            break
    if best is None:
        raise RuntimeError("synth: the ground around the person is not visible in frame 0; "
                           "lower the camera's look-at height or move it closer")
    return best


def synthesize(config: SynthConfig, motion: Motion | None = None, progress=None, allocate=None) -> SynthScene:
    """Generate a synthetic scene.

    Parameters
    ----------
    config : SynthConfig
    motion : Motion, optional
        A ready motion (tests); default: from ``config.driver``.
    progress : callable, optional
        ``progress(iterable, total=..., desc=...)`` wrapper for the frame loop.
    allocate : callable, optional
        ``allocate(shape, dtype)`` gives the (T, ...) arrays the frames, backgrounds and masks are written
        into, in frame order (the engine's ``Context.allocate``: chunks on disk for a long clip);
        default zero-filled ndarrays.

    Returns
    -------
    SynthScene
    """
    cfg = config.resolved()
    ss = np.random.SeedSequence(cfg.seed)
    r_world, r_body, r_cam, r_light, r_noise, r_motion, r_distr = (np.random.default_rng(s) for s in ss.spawn(7))
    golf = cfg.activity == "golf"
    if motion is None:
        motion = _default_motion(cfg, r_motion)
    if (cfg.body_scale, cfg.leg_scale, cfg.arm_scale) != (1.0, 1.0, 1.0):
        sk_s, J_s = scale_body_motion(motion.skeleton, motion.joints, cfg.body_scale, cfg.leg_scale, cfg.arm_scale)
        motion = Motion(sk_s, J_s, motion.root_rot, motion.source, motion.key_frames, motion.key_names)
    body = synth_body(r_body, girth=cfg.girth or None, lr_clothing=cfg.lr_clothing)
    _ground_feet(body, motion)
    sk, J = motion.skeleton, motion.joints
    T = len(J)
    heading = heading_from_joints(sk, J)
    key_frames, key_names = _key_postures(cfg, motion)
    body_height = float(np.percentile(J[:, sk.index("head"), 2], 50))
    wob = None if cfg.wobble < 0 else cfg.wobble
    track = camera_track(J[:, 0], cfg.camera, cfg.width, cfg.height, cfg.person_px, body_height,
                         cfg.distance, cfg.cam_height, cfg.azimuth, wob, cfg.fps, r_cam,
                         look_height=0.55 * body_height, orbit_rate=cfg.orbit_rate)
    layout = _Layout.of(J, track.centers)
    world = _static_world(cfg, layout, r_world)
    world.distractors = _distractors(cfg, layout, sk, J, heading, r_distr)
    club = _club(sk, body) if golf and cfg.club else None
    H_ground = normalize_homography(ground_homography(track.K, track.R, track.t))
    frames, background, mask, boxes = _render_frames(cfg, world, body, club, J, heading, track, H_ground,
                                                     lighting_drift(T, cfg.lighting, r_light), r_noise, progress,
                                                     allocate)
    root = np.concatenate([J[:, 0], root_rotvec(motion.root_rot)], axis=1)
    gt = {"markers": markers_from_joints(sk, J), "marker_names": np.array(MARKER_NAMES, dtype=str),
          "root_pos": J[:, 0].copy(), "heading": heading, "root": root, "key_frames": np.asarray(key_frames, int),
          "key_names": np.array(key_names, dtype=str).reshape(-1), "R": track.R, "t": track.t,
          "K": np.repeat(track.K[None], T, axis=0), "H_ground": H_ground, "background": background,
          "person_mask": mask, "person_box": boxes, "activity": cfg.activity, "trial": motion.source,
          "joints": J}
    cam0 = Camera(track.K, track.R[0], track.t[0], cfg.width, cfg.height)
    ip, gp = _ground_reference_points(cam0, J[0, 0, :2])
    return SynthScene(cfg, frames, track.K, track.R, track.t, track.static, gt, ip, gp)


def _default_motion(cfg: SynthConfig, rng: np.random.Generator) -> Motion:
    """The driver's motion placed on the configured ground path (golf: standing still)."""
    if cfg.activity == "golf":
        path = make_path("straight", 1.0)
    else:
        est = 1.6 * cfg.n_frames / cfg.fps + 10.0
        path = make_path(cfg.path, est, radius=cfg.radius, amplitude=cfg.amplitude,
                         wavelength=cfg.wavelength, start=(-cfg.radius, 0.0) if cfg.path == "circle" else (0.0, 0.0),
                         heading=-np.pi / 2 if cfg.path == "circle" else 0.0)
    return _model_motion(cfg, path, rng) if cfg.driver == "model" else _trial_motion(cfg, path)


def _key_postures(cfg: SynthConfig, motion: Motion) -> tuple[np.ndarray, tuple[str, ...]]:
    """Frames and names of the key postures: found in a trial's motion, given by a model's."""
    if motion.source.startswith("model:"):
        return motion.key_frames, motion.key_names
    try:
        kp = find_keyposes(cfg.activity, motion.skeleton, motion.joints, cfg.fps)
        return kp.frames.astype(int), tuple(kp.names)
    except ValueError as e:
        log.warning("key postures not found in %s: %s", motion.source, e)
        return np.zeros(0, int), ()


@dataclass
class _Layout:
    """Where the person walks and the cameras stand, for placing the clutter."""

    track_xy: np.ndarray     # (T, 2) root on the ground, metres
    centers: np.ndarray      # (T, 3) camera centres
    centre: np.ndarray       # (2,) middle of the walk
    reach: float             # largest distance of the walk from its middle, metres
    sample: np.ndarray       # frames whose camera views must stay clear

    @classmethod
    def of(cls, J: np.ndarray, centers: np.ndarray) -> "_Layout":
        track_xy = J[:, 0, :2]
        centre = 0.5 * (track_xy.min(axis=0) + track_xy.max(axis=0))
        reach = float(np.max(np.linalg.norm(track_xy - centre, axis=1)))
        T = len(J)
        return cls(track_xy, centers, centre, reach, np.linspace(0, T - 1, min(T, 60)).astype(int))

    def place(self, rng, n, ring, clearance, sizes=None, min_sep=1.0):
        """``n`` ground positions in ``ring`` (metres from the middle) clear of the walk and the views."""
        kw = {} if sizes is None else {"sizes": sizes}
        return place_clutter(rng, self.track_xy[::2], self.centers[self.sample, :2], self.track_xy[self.sample], n,
                             ring, self.centre, clearance=clearance, min_sep=min_sep, **kw)


def _static_world(cfg: SynthConfig, lay: _Layout, rng: np.random.Generator):
    """Ground covering the walk and the cameras, walls around, boxes and crates (random draws in order)."""
    xy = np.concatenate([lay.track_xy, lay.centers[:, :2]])
    lo, hi = xy.min(axis=0) - 15.0, xy.max(axis=0) + 15.0
    world = build_world(rng, (lo[0], hi[0], lo[1], hi[1]), res=0.025)
    sizes_w = rng.uniform(3.0, 6.0, cfg.n_walls)
    wall_pos = lay.place(rng, cfg.n_walls, (lay.reach + 3.0, lay.reach + 10.0), 1.5, sizes=sizes_w / 2)
    for p, L in zip(wall_pos, sizes_w):
        yaw = np.arctan2(*(p - lay.centre)[::-1]) + np.pi / 2 + rng.uniform(-0.4, 0.4)
        style = ("brick", "poster", "plaster")[int(rng.integers(0, 3))]
        world.faces += box_faces(p, (L, 0.3, rng.uniform(2.0, 3.2)), yaw, style, rng, 40.0)
    sizes_b = rng.uniform(0.5, 1.5, cfg.n_boxes)
    box_pos = lay.place(rng, cfg.n_boxes, (0.0, lay.reach + 7.0), 1.2, sizes=sizes_b * 0.75)
    for p, s in zip(box_pos, sizes_b):
        style = ("crate", "poster", "brick", "plaster")[int(rng.integers(0, 4))]
        dims = (s * rng.uniform(0.8, 1.3), s * rng.uniform(0.8, 1.3), s * rng.uniform(0.7, 1.4))
        world.faces += box_faces(p, dims, rng.uniform(0, np.pi), style, rng, 50.0)
    return world


def _distractors(cfg: SynthConfig, lay: _Layout, sk: Skeleton, J: np.ndarray, heading: np.ndarray,
                 rng: np.random.Generator) -> Primitives | None:
    """Static people posed from training trials (or from this motion without mocap), or None."""
    poses = (_distractor_poses(cfg, rng, cfg.n_distractors) if cfg.driver == "trial"
             else _model_distractor_poses(cfg, rng, cfg.n_distractors))
    while len(poses) < cfg.n_distractors:
        f = int(rng.integers(0, len(J)))
        Jd = (J[f] - np.array([J[f, 0, 0], J[f, 0, 1], 0.0])) @ rot_z(np.asarray(-heading[f])).T
        poses.append((sk, Jd))
    d_pos = lay.place(rng, len(poses), (1.0, lay.reach + 6.0), 1.3)
    prims = []
    for k, (p, (skd, Jd)) in enumerate(zip(d_pos, poses)):
        bd = synth_body(rng, label_offset=100 * (k + 1))
        yaw = rng.uniform(-np.pi, np.pi)
        Jw = Jd @ rot_z(np.asarray(yaw)).T + np.array([p[0], p[1], 0.0])
        Jw[:, 2] -= bd.foot_clearance(Jw[None])[0]
        prims.append(bd.primitives(Jw, yaw))
    return Primitives.concatenate(prims) if prims else None


def _render_frames(cfg: SynthConfig, world, body: SynthBody, club, J: np.ndarray, heading: np.ndarray, track,
                   H_ground: np.ndarray, gains: np.ndarray, r_noise: np.random.Generator, progress=None,
                   allocate=None):
    """Frames (T, H, W, 3), backgrounds, person masks (T, H, W) and body boxes (T, 4) of the scene."""
    T = len(J)
    eff = Effects(cfg.noise, cfg.blur, cfg.jpeg)
    alloc = allocate or (lambda shape, dtype: np.zeros(shape, dtype))
    frames = alloc((T, cfg.height, cfg.width, 3), np.uint8)
    background = alloc((T, cfg.height, cfg.width, 3), np.uint8)
    mask = alloc((T, cfg.height, cfg.width), bool)
    boxes = np.zeros((T, 4), np.int32)
    static_cache = None
    it = range(T) if progress is None else progress(range(T), total=T, desc="synth")
    for i in it:
        cam = Camera(track.K, track.R[i], track.t[i], cfg.width, cfg.height)
        if track.static and static_cache is not None:
            wcol, wdep, wground = static_cache
        else:
            wcol, wdep, wground = render_world(world, cam)
            if track.static:
                static_cache = (wcol, wdep, wground)
            elif cfg.motion_blur > 0:
                L, ang = _image_motion(H_ground, i, cfg.width, cfg.height)
                if cfg.motion_blur * L >= 1.5:
                    wcol = blur(wcol, 0.0, cfg.motion_blur * L, ang)
        img = wcol.copy()
        bg = wcol
        if cfg.shadow > 0:
            _cast_shadow(img, wground, cam, J[i], cfg.shadow)
        prims = body.primitives(J[i], heading[i])
        if club is not None:
            prims = Primitives.concatenate([prims, club(J[i])])
        pr = render_primitives(prims, cam, light_dir=world.light_dir, ambient=cfg.ambient, diffuse=cfg.diffuse)
        u0, v0, u1, v1 = pr.box
        if u1 > u0 and v1 > v0:
            m = (pr.label > 0) & (pr.depth < wdep[v0:v1, u0:u1])
            img[v0:v1, u0:u1][m] = pr.color[m]
            mask[i, v0:v1, u0:u1] = m
            ys, xs = np.nonzero(m & (pr.label <= body.n_parts))
            if len(xs):
                boxes[i] = (u0 + xs.min(), v0 + ys.min(), u0 + xs.max() + 1, v0 + ys.max() + 1)
        frames[i] = apply_effects(apply_gain(img, gains[i]), eff, r_noise)
        background[i] = blur(apply_gain(bg, gains[i]), eff.blur)
    return frames, background, mask, boxes


def _image_motion(H_ground: np.ndarray, i: int, width: int, height: int) -> tuple[float, float]:
    """Image displacement (pixels per frame, direction in radians) of the ground point seen at the
    image centre in frame i, from frame i to i + 1 (i - 1 to i for the last frame)."""
    a, b = (i, i + 1) if i + 1 < len(H_ground) else (i - 1, i)
    if a < 0:
        return 0.0, 0.0
    c = np.array([[(width - 1) / 2.0, (height - 1) / 2.0]])
    g = apply_homography(np.linalg.inv(H_ground[a]), c)
    d = apply_homography(H_ground[b], g)[0] - apply_homography(H_ground[a], g)[0]
    if not np.isfinite(d).all():
        return 0.0, 0.0
    return float(np.hypot(*d)), float(np.arctan2(d[1], d[0]))


def _club(sk: Skeleton, body: SynthBody):
    """A golf club held in both hands: a 1 m steel shaft (radius 1.2 cm) continuing the line from the
    elbows to the hands, and a head (3 cm) at its end. Returns a function joints (B, 3) -> Primitives
    labelled after the body's parts."""
    il, ir = sk.index("lhand"), sk.index("rhand")
    el, er = sk.index("lhumerus"), sk.index("rhumerus")
    th, tw = body.texture.shape[1:3]
    tex = np.empty((2, th, tw, 3), np.uint8)
    tex[0] = (170, 170, 165)
    tex[0, :, ::6] = (120, 120, 118)
    tex[1] = (40, 40, 45)
    lab = body.label_offset + body.n_parts + np.array([1, 2])

    def prims(J: np.ndarray) -> Primitives:
        hands = 0.5 * (J[il] + J[ir])
        d = hands - 0.5 * (J[el] + J[er])
        d = d / max(np.linalg.norm(d), 1e-6)
        a = np.stack([hands - 0.06 * d, hands + 0.92 * d])
        b = np.stack([hands + 0.95 * d, hands + 1.02 * d])
        ref = np.tile(np.cross(d, [0.0, 0.0, 1.0]) + [1e-3, 0, 0], (2, 1))
        return Primitives(a, b, np.array([0.012, 0.03]), np.array([0.010, 0.028]),
                          np.zeros(2, int), lab, tex, ref)
    return prims


def _cast_shadow(img: np.ndarray, ground: np.ndarray, cam: Camera, joints: np.ndarray, strength: float
                 ) -> None:
    """Darken the ground under the person: a soft blob around the feet and the root (in place)."""
    c = joints[:, :2].mean(axis=0)
    spread = np.ptp(joints[:, :2], axis=0) / 2 + 0.25
    corners = np.array([[c[0] - 2 * spread[0], c[1] - 2 * spread[1]], [c[0] + 2 * spread[0], c[1] - 2 * spread[1]],
                        [c[0] + 2 * spread[0], c[1] + 2 * spread[1]], [c[0] - 2 * spread[0], c[1] + 2 * spread[1]]])
    Hg = cam.ground_homography()
    uv = apply_homography(Hg, corners)
    if not np.isfinite(uv).all():
        return
    H, W = ground.shape
    u0, v0 = np.maximum(np.floor(uv.min(axis=0)).astype(int), 0)
    u1, v1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 1, [W, H])
    if u1 <= u0 or v1 <= v0:
        return
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    g = apply_homography(np.linalg.inv(Hg), np.stack([uu, vv], axis=-1).reshape(-1, 2)).reshape(v1 - v0, u1 - u0, 2)
    d2 = (((g - c) / spread) ** 2).sum(axis=-1)
    att = 1.0 - strength * np.exp(-d2) * ground[v0:v1, u0:u1]
    reg = img[v0:v1, u0:u1]
    reg[:] = np.clip(reg * att[..., None], 0, 255).astype(np.uint8)
