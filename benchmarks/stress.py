"""Stress worlds: accuracy as a distribution over many synthetic scenes we did not tune on.

    python benchmarks/stress.py                       # walking: the 48-scene design (about an hour cold, shared cores)
    python benchmarks/stress.py --activity golf       # golf: the 24-scene design
    python benchmarks/stress.py --quick               # a handful of short scenes (smoke)
    python benchmarks/stress.py --scenes 16 --jobs 0  # the first 16 scenes; as many at once as idle cores
    python benchmarks/stress.py --list                # print the design only
    python benchmarks/stress.py --markdown notes.md   # also write the tables as Markdown
    python benchmarks/stress.py --json now.json --baseline then.json   # per scene, then and now

On a shared machine keep ``--jobs 1`` (the default) and run under ``nice -n 10``; ``--jobs 0`` takes the
cores the load average leaves idle, and an explicit ``--jobs N`` on a loaded machine warns.

Every scene is rendered by our generator (``keypose_flow.scenes.synth``) and written as a *plain* bundle
(frames, ``camera.yaml`` with the intrinsics, the static-camera flag and nine ground points of frame 0;
no per-frame extrinsics, no ``groundtruth.h5``), which ``pipelines/walking.yaml`` (golf:
``pipelines/golf.yaml``) reads through ``source/video``::

    keypose-flow run pipelines/walking.yaml --swap scene=source/video --set scene.bundle=DIR \\
        --set scene.groundtruth=false --until STAGE

so no ground truth reaches the pipeline. The truth (``truth.h5`` beside the bundle) is used only to
score the poses a user gets: those of the stage feeding ``evaluate``'s ``poses`` input (``refine``
today; :func:`poses_stage`), with ``keypose_flow.evaluation``.

Walking design (``--activity walking``)
---------------------------------------
The grid: every walking trial of ``splits.yaml`` (train and test, 4 subjects) × camera (static, follow,
orbit, hand-held) × direction of travel relative to the camera (side: the camera at ±90° from the
direction of travel; 3/4: ±45°, the walker approaching obliquely; toward: 0° ± 10°; away: 180° ± 10°;
the sign is drawn per scene) × the person 60–250 px tall × clothing with identical colours left and
right (``lr_clothing="same"``) × body proportions and shading unlike the refiner's standard body
(stature ×0.88–1.12, legs ×0.94–1.08, arms ×0.92–1.08, girth ×0.85–1.20, ambient 0.30–0.60 and
diffuse 0.40–0.90 light). The design samples it in rounds of 16 scenes, one per (camera, direction)
cell, cells in a seeded order: rounds 0 and 1 drive the cells with the two test trials (each cell gets
07_03 once and 05_01 once), round 2 with the eight training trials (two cells each), then train and
test rounds alternate. Within a round the person's height is stratified over the 16 cells
(log-uniform strata from 60 to 250 px; the static side and 3/4 cells take the two smallest, so that
the walk across a static camera's view stays in the image, and are cut to the frames it lasts, at
least 60); persons above 150 px get a 480×360 image (640×480 for a static camera, which sees the
walker up to 1.3 times larger at the near end), the others 320×240.
Static cameras watch a straight walk; moving ones follow a straight walk, a circle (radius 4–8 m) or
an S-curve. The orbiting camera turns around the walker at ±0.35 rad/s (20°/s), starting at the cell's
direction. 100 frames at 25 fps (4 s, three or four gait cycles).

Golf design (``--activity golf``)
---------------------------------
Swings 64_01–64_10 (``train``: 64_01–64_07, ``test``: 64_08–64_10) × camera elevation 5–35° (the
angle under which the camera sees the golfer's feet: camera height = distance · tan(elevation)) ×
distance 4–9 m × the golfer facing the image's left or right (the camera at +15…60° or −15…60° of
azimuth from face-on). Half the scenes use the test swings (each equally often), half the training
swings; within each half, elevation and distance are stratified (a Latin hypercube over the scenes of
the half). A fixed lens: the golfer is 100 px tall at 6 m (67–150 px over 9–4 m); 320×240 beyond 6.5 m,
480×360 from 5 to 6.5 m, 640×480 nearer (so that the club at the top and in the finish stays in the
image); static camera, the whole trial.

Scores (per scene)
------------------
Walking: ``chain`` — whether the *output* has the right leg in front (:func:`leg_order_agreement`:
over the mid-stride frames, where the true ankles are 15 cm or more apart along the walk, the fraction
whose left-minus-right ankle order agrees with the truth's; a *mirror* below 0.5), so that a refine
stage which swaps to the rival chain is judged by what it outputs; *lost* when the retained detections
stand more than 0.75 m from the person on average (then the timing says nothing about the legs); the
chain is correct when neither. The linker's own chain is kept as a diagnostic (``link`` in the chain
column: the median |phase| of the retained key frames within the truth's gait cycle, 0 at a
left-front key posture, 0.5 at the mirror; ``link_mirror`` when 0.25 or more). ``warned`` — the
linker's ``left_right_ambiguous`` fired; a *silent mirror* is a mirror without that warning. MPJPE (absolute and pelvis-relative, mm) and root |ΔX|, |ΔY| (cm)
and heading (°, hip line of both) over the frames the refiner marks valid, with the coverage beside.
Golf: MPJPE over *all* frames (frames without a pose take the nearest posed frame's, what a user of
the output would see), MPJPE over the covered frames, coverage, depth error (the root along the
camera's horizontal line of sight, cm, mean over frames), and the retained address / top / finish
frames against the truth's. A run that fails counts as failed (worst) in the distributions.
Walking MPJPE and root errors are also taken over every frame (frames without a pose take the nearest
posed frame's), with MPJPE over the covered frames and the coverage beside.

Diagnostics per scene: where the retained detections stand against the truth (``track m``), their
heading error, the registration's error at the person, and a ``cause`` — the first of failed,
registration, lost (detections more than 0.75 m from the person; lost:depth when mostly along the
line of sight), flip (front/back, heading off by more than 90°), mirror, depth (the root along the
line of sight off by more than 10 cm golf / 15 cm walking), placement (across it), pose (MPJPE
> 120 mm), ok; and a breakdown per factor value (camera, direction, size; golf: elevation, distance,
facing).

Where the error enters (``enters``, :func:`error_enters`; the ``trace`` column, :func:`stage_trace`): the
truth is followed through the stages *in the image*, so that a lost track is told apart from
detections on the person whose ground point is off. Per scene: the fraction of frames whose person box
is on her (P, IoU >= 0.3 with her true box), whose detector / person-track-filter hypotheses include
one on her (D / F: a ground anchor within 0.3 of her height of the image point under her true root),
the fraction of the retained detections on her (L), their anchors' median offset below that point (dv,
of her height; < 0: above it, placed too far) and their templates' height error (dh), their ground
error (g, m), and the depth after the placement stage (golf: after the initialiser). ``enters`` names
the first stage that goes wrong: persons, detect, filter, link (the stage that lost her at the frames of
the retained detections off her), registration, anchor (on her in the image, the ground point more
than 0.75 m off), view (front/back), chain (the other leg in front), place / init (the depth), refine;
``-`` when none. A later stage may repair an earlier one's error (the placement stage re-derives the
depth that an ``anchor`` error puts off), so ``cause`` (what dominates the output's error) is kept.

Targets: after the distributions the harness prints the issues' "Must show" figures on the test-trial
scenes, measured against their targets (:func:`targets`): walking (#15) chain correct >= 95 %, 0
silent mirrors, MPJPE over every frame median <= 80 mm, 90th percentile <= 130 mm, worst <= 200 mm;
golf (#17) MPJPE over all frames <= 80 mm (mean), coverage 1.00 (every scene), depth <= 5 cm (mean);
golf adds a table per camera elevation (5-15, 15-25, 25-35°), test and train scenes apart.

Caching: the rendered scenes live in ``<cache>/stress/scenes/``, keyed by the scene's configuration and
:data:`SCENE_VERSION` only: they are rendered once, and a change of the algorithms' files the generator
imports (mocap readers, camera, renderer) re-renders nothing, so runs on different commits score the
same world (``generator.txt`` records the generator's digest at rendering; ``--rerender`` renders
again). The pipeline's stages live in the engine cache (a stage whose code and inputs did not change is
a hit), and each scene's scores in ``<cache>/stress/results/``, keyed by the scene, a fingerprint of
the code (``keypose_flow/``, ``plugins/``, the pipeline file) and :data:`SCORE_VERSION`: a rerun on
unchanged code reads the scores back in a second; only the pipeline reruns when the code changes.
``--rescore`` scores the stored runs again without running (``--manifest-code FP`` those of another
checkout, e.g. the baseline's: ``--cache /work/stress-baseline/cache --manifest-code 986ff90a36eb``).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import re  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from dataclasses import asdict, dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_MOCAP = ROOT.parent / "shared" / "mocap" / "cmu"

CAMERAS = ("static", "follow", "orbit", "handheld")
DIRECTIONS = ("side", "3/4", "toward", "away")
WALK_FRAMES = 100
QUICK_FRAMES = 75
PX_RANGE = (60.0, 250.0)
LARGE_PX = 150.0          # above: 480x360 images
WALK_SPEED_MAX = 1.35     # m/s, for the static camera's field of view (the fastest trials, bent paths)
STATIC_MIN_FRAMES = 60
LOST_M = 0.75             # retained detections farther than this from the person (mean): a lost track
GOLF_ELEV_DEG = (5.0, 35.0)
GOLF_DIST_M = (4.0, 9.0)
GOLF_AZ_DEG = (15.0, 60.0)
GOLF_PX_AT_6M = 100.0
GOLF_NEAR_M = 6.5         # nearer: 480x360 (the club at the top and in the finish stays in the image)
GOLF_NEARER_M = 5.0       # nearer: 640x480
PIPELINES = {"walking": ROOT / "pipelines" / "walking.yaml", "golf": ROOT / "pipelines" / "golf.yaml"}
#: generator sources recorded beside a rendered scene (``generator.txt``); they do not key it
GENERATOR_SOURCES = ("keypose_flow/scenes", "keypose_flow/render/zbuffer.py", "keypose_flow/mocap",
                     "keypose_flow/camera.py")
#: version of the rendered worlds: a scene is keyed by its spec and this, so that a change of the
#: algorithms' files the generator imports (mocap readers, camera, renderer: other owners) neither
#: re-renders nor silently changes the world compared across commits; bump it when the generator's
#: output is meant to change (``--rerender`` renders again without a bump)
SCENE_VERSION = "1"
#: version of the scoring (keys the cached scores with the code)
SCORE_VERSION = "4"
#: code whose content keys the cached scores (with the pipeline file)
CODE_SOURCES = ("keypose_flow", "plugins")
#: issue #15 / #17 "Must show" targets on the test-trial scenes
WALK_TARGETS = {"chain_correct_frac": 0.95, "silent_mirrors": 0, "mpjpe_median": 80.0, "mpjpe_p90": 130.0,
                "mpjpe_worst": 200.0}
GOLF_TARGETS = {"mpjpe_mean": 80.0, "coverage_min": 1.0, "depth_mean": 5.0}
LEG_SEP_M = 0.15          # frames whose true ankles are this far apart along the walk judge leg order


# ------------------------------------------------------------------------------------------------ design
@dataclass
class SceneSpec:
    """One scene of a stress design: what to render and how to label it.

    Lengths in metres, angles in degrees (a report's units; converted for ``SynthConfig``).
    """

    name: str
    activity: str
    trial: str
    split: str                       # "train" | "test"
    camera: str
    direction: str                   # walking: side | 3/4 | toward | away; golf: left | right (facing)
    azimuth_deg: float               # camera azimuth relative to the direction of travel (golf: face-on)
    person_px: float
    width: int
    height: int
    path: str = "straight"
    radius: float = 5.0
    distance: float = 7.0
    cam_height: float = 2.0
    elevation_deg: float = float("nan")
    orbit_rate: float = float("nan")
    body_scale: float = 1.0
    leg_scale: float = 1.0
    arm_scale: float = 1.0
    girth: float = 1.0
    ambient: float = 0.45
    diffuse: float = 0.65
    n_frames: int = 0
    seed: int = 0
    extra: dict = field(default_factory=dict)

    def synth_config(self, mocap_dir: str):
        """The generator's configuration of this scene."""
        from keypose_flow.scenes.synth import SynthConfig
        return SynthConfig(activity=self.activity, driver="trial", trial=self.trial, mocap_dir=mocap_dir,
                           n_frames=self.n_frames, width=self.width, height=self.height, path=self.path,
                           radius=self.radius, camera=self.camera, distance=self.distance,
                           cam_height=self.cam_height, azimuth=math.radians(self.azimuth_deg),
                           person_px=self.person_px, orbit_rate=self.orbit_rate, lr_clothing="same",
                           body_scale=self.body_scale, leg_scale=self.leg_scale, arm_scale=self.arm_scale,
                           girth=self.girth, ambient=self.ambient, diffuse=self.diffuse, seed=self.seed,
                           name=self.name, **self.extra)

    def key(self) -> str:
        d = asdict(self)
        return hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def read_splits(mocap_dir: Path) -> dict:
    """``splits.yaml`` of the CMU folder: {"walking": {"train": [...], "test": [...]}, "golf": ...} as
    trial names such as ``"07_03"``."""
    import yaml
    p = Path(mocap_dir) / "splits.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"stress: no {p}; pass --mocap with the CMU folder (../shared/mocap/cmu)")
    y = yaml.safe_load(p.read_text())

    def names(items):
        out = []
        for it in items:
            s = it["trial"] if isinstance(it, dict) else it
            out.append(Path(str(s)).stem)
        return out
    return {act: {sp: names(y[act][sp]) for sp in ("train", "test")} for act in ("walking", "golf")}


def _strata(rng: np.random.Generator, n: int, lo: float, hi: float, log: bool = False) -> np.ndarray:
    """n values, one in each of n equal strata of [lo, hi] (log scale if asked), in random order."""
    u = (rng.permutation(n) + rng.uniform(size=n)) / n
    if log:
        return np.exp(np.log(lo) + u * (np.log(hi) - np.log(lo)))
    return lo + u * (hi - lo)


def static_fit_frames(person_px: float, width: int, azimuth_deg: float, fps: float = 25.0,
                      stature: float = 1.75, margin: float = 1.0) -> int:
    """Frames a walk across a static camera's view lasts before the walker leaves the image.

    At the person's distance the image is ``0.85 * width / (person_px / stature)`` metres wide; the walk
    must fit in it with ``margin`` metres to spare, its across-the-view part being
    ``WALK_SPEED_MAX * duration * |sin(azimuth)|``.
    """
    view_m = 0.85 * width * stature / person_px - margin
    across = WALK_SPEED_MAX * max(abs(math.sin(math.radians(azimuth_deg))), 0.2)
    return int(max(view_m, 0.0) / across * fps)


def walking_design(splits: dict, n_scenes: int = 48, seed: int = 0, n_frames: int = WALK_FRAMES
                   ) -> list[SceneSpec]:
    """The walking stress design (see the module docstring); the first ``n_scenes`` scenes.

    Parameters
    ----------
    splits : dict
        :func:`read_splits` output.
    n_scenes : int
        How many scenes (any prefix of the design is balanced over the cells round by round).
    seed : int
        Seed of the design's random choices (and, offset by the index, of every scene).
    n_frames : int
        Frames per scene.
    """
    train, test = splits["walking"]["train"], splits["walking"]["test"]
    cells = [(c, d) for c in CAMERAS for d in DIRECTIONS]
    nc = len(cells)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 15]))
    out: list[SceneSpec] = []
    r = 0
    n_train_rounds = 0
    n_test_rounds = 0
    while len(out) < n_scenes:
        split = "test" if r in (0, 1) or (r >= 2 and r % 2 == 1) else "train"
        order = rng.permutation(nc)
        px = np.sort(_strata(rng, nc, *PX_RANGE, log=True))
        # a static camera sees a walk across the view whole only if the person is small enough: the
        # static side and 3/4 cells take the two smallest strata, the others the rest in random order
        narrow = [j for j, ci in enumerate(order) if cells[ci][0] == "static" and cells[ci][1] in ("side", "3/4")]
        rest = [j for j in range(nc) if j not in narrow]
        sizes = np.empty(nc)
        sizes[narrow] = px[:len(narrow)][rng.permutation(len(narrow))]
        sizes[rest] = px[len(narrow):][rng.permutation(len(rest))]
        px = sizes
        for j, ci in enumerate(order):
            if len(out) >= n_scenes:
                break
            cam, direc = cells[ci]
            if split == "test":
                trial = test[(ci + n_test_rounds) % len(test)]
            else:
                trial = train[(ci + 3 * n_train_rounds) % len(train)]
            sign = 1.0 if rng.uniform() < 0.5 else -1.0
            base = {"side": 90.0, "3/4": 45.0, "toward": 0.0, "away": 180.0}[direc]
            az = sign * base + (rng.uniform(-10, 10) if direc in ("toward", "away") else 0.0)
            p = float(px[j])
            big = p > LARGE_PX
            width, height = (480, 360) if big else (320, 240)
            if big and cam == "static":     # walking towards / away from a static camera: the near end
                width, height = 640, 480    # is up to 1.3 times the mean size, lower in the image
            frames = n_frames
            if cam == "static" and direc in ("side", "3/4"):
                frames = min(n_frames, max(STATIC_MIN_FRAMES, static_fit_frames(p, width, az)))
            if cam == "static":
                path, radius = "straight", 5.0
            else:
                path = ("straight", "circle", "s_curve")[int(rng.integers(0, 3))]
                radius = float(rng.uniform(4.0, 8.0))
            i = len(out)
            spec = SceneSpec(
                name=f"w{i:02d}_{trial}_{cam}_{direc.replace('/', '')}_{int(round(p))}px",
                activity="walking", trial=trial, split=split, camera=cam, direction=direc,
                azimuth_deg=round(float(az), 2), person_px=round(p, 1), width=width, height=height, path=path, radius=round(radius, 2),
                distance=round(float(rng.uniform(5.0, 9.0)), 2), cam_height=round(float(rng.uniform(1.5, 2.6)), 2),
                orbit_rate=(round(float(rng.choice([-1, 1]) * 0.35), 3) if cam == "orbit" else float("nan")),
                body_scale=round(float(rng.uniform(0.88, 1.12)), 3), leg_scale=round(float(rng.uniform(0.94, 1.08)), 3),
                arm_scale=round(float(rng.uniform(0.92, 1.08)), 3), girth=round(float(rng.uniform(0.85, 1.20)), 3),
                ambient=round(float(rng.uniform(0.30, 0.60)), 3), diffuse=round(float(rng.uniform(0.40, 0.90)), 3),
                n_frames=frames, seed=1000 * seed + i)
            out.append(spec)
        if split == "test":
            n_test_rounds += 1
        else:
            n_train_rounds += 1
        r += 1
    return out


def golf_design(splits: dict, n_scenes: int = 24, seed: int = 0, n_frames: int = 0) -> list[SceneSpec]:
    """The golf stress design (see the module docstring); ``n_scenes`` scenes, half on test swings."""
    train, test = splits["golf"]["train"], splits["golf"]["test"]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 17]))
    n_test = (n_scenes + 1) // 2
    out: list[SceneSpec] = []
    for split, trials, n in (("test", test, n_test), ("train", train, n_scenes - n_test)):
        if n <= 0:
            continue
        elev = _strata(rng, n, *GOLF_ELEV_DEG)
        dist = _strata(rng, n, *GOLF_DIST_M)
        for k in range(n):
            trial = trials[k % len(trials)]
            facing = ("left", "right")[k % 2]
            az = rng.uniform(*GOLF_AZ_DEG) * (1.0 if facing == "left" else -1.0)
            d, e = float(dist[k]), float(elev[k])
            w, h = (320, 240) if d > GOLF_NEAR_M else (480, 360) if d > GOLF_NEARER_M else (640, 480)
            i = len(out)
            out.append(SceneSpec(
                name=f"g{i:02d}_{trial}_{facing}_e{int(round(e))}_d{d:.1f}", activity="golf", trial=trial,
                split=split, camera="static", direction=facing, azimuth_deg=round(float(az), 2),
                person_px=round(GOLF_PX_AT_6M * 6.0 / d, 1), width=w, height=h, distance=round(d, 2),
                cam_height=round(d * math.tan(math.radians(e)), 3), elevation_deg=round(e, 2),
                body_scale=round(float(rng.uniform(0.90, 1.10)), 3), leg_scale=round(float(rng.uniform(0.95, 1.06)), 3),
                arm_scale=round(float(rng.uniform(0.94, 1.06)), 3), girth=round(float(rng.uniform(0.88, 1.15)), 3),
                ambient=round(float(rng.uniform(0.30, 0.60)), 3), diffuse=round(float(rng.uniform(0.40, 0.90)), 3),
                n_frames=n_frames, seed=1000 * seed + 500 + i))
    # interleave test and train so that a prefix holds both
    te = [s for s in out if s.split == "test"]
    tr = [s for s in out if s.split == "train"]
    mixed = [s for pair in zip(te, tr) for s in pair] + te[len(tr):] + tr[len(te):]
    return mixed


def quick_design(activity: str, splits: dict) -> list[SceneSpec]:
    """A handful of short scenes (smoke): walking 4 scenes of 50 frames, golf 2 swings."""
    if activity == "walking":
        full = walking_design(splits, 48, seed=0, n_frames=QUICK_FRAMES)
        # one per camera, small persons only (320x240), test and train trials
        pick, seen = [], set()
        for s in full:
            if s.camera not in seen and s.width == 320:
                pick.append(s)
                seen.add(s.camera)
        return pick
    full = golf_design(splits, 24, seed=0)
    return full[:2]


# ----------------------------------------------------------------------------------------------- caching
def _digest_paths(paths, root: Path = ROOT) -> str:
    h = hashlib.sha1()
    for rel in paths:
        p = root / rel
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            if "__pycache__" in f.parts:
                continue
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def generator_fingerprint() -> str:
    """Digest of the generator's source (a change re-renders the scenes)."""
    return _digest_paths(GENERATOR_SOURCES)


def code_fingerprint(pipeline: Path) -> str:
    """Digest of the method's source and the pipeline file (a change reruns the scores)."""
    h = hashlib.sha1((_digest_paths(CODE_SOURCES) + Path(pipeline).read_text()).encode())
    return h.hexdigest()[:12]


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                             timeout=20).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                               capture_output=True, text=True, timeout=20).stdout.strip()
        return out + ("+dirty" if dirty else "")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"


# ------------------------------------------------------------------------------------------------ render
TRUTH_KEYS = ("markers", "marker_names", "root_pos", "heading", "key_frames", "key_names", "R", "t", "K",
              "H_ground", "person_box", "activity", "trial")


def scene_folder(spec: SceneSpec, scenes_dir: Path) -> Path:
    """``<scenes_dir>/<name>-<key>``: the key is the spec's and :data:`SCENE_VERSION` only."""
    key = hashlib.sha1((spec.key() + "|scene-version|" + SCENE_VERSION).encode()).hexdigest()[:10]
    return Path(scenes_dir) / f"{spec.name}-{key}"


def render_scene(spec: SceneSpec, scenes_dir: Path, mocap_dir: str, rerender: bool = False) -> Path:
    """Render a scene once: ``<scenes_dir>/<name>-<key>/bundle`` (plain bundle) and ``truth.h5``.

    Returns the scene folder. A folder with its ``done`` marker is reused (unless ``rerender``), whatever
    the generator's source is now: the world stays the one measured before (``generator.txt`` records
    the generator's digest at rendering).
    """
    from keypose_flow.scenes.bundle import write_bundle, write_groundtruth
    from keypose_flow.scenes.synth import synthesize

    folder = scene_folder(spec, scenes_dir)
    if (folder / "done").is_file() and not rerender:
        return folder
    if folder.exists():
        shutil.rmtree(folder)
    tmp = folder.with_name(folder.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    sc = synthesize(spec.synth_config(mocap_dir))
    # a plain bundle: what a user would have (intrinsics, a static flag, ground points of one frame)
    write_bundle(tmp / "bundle", sc.frames, sc.config.fps, sc.K, name=spec.name, static_camera=sc.static_camera,
                 ref_frame=0, image_points=sc.ground_image_points, ground_points=sc.ground_points,
                 video_format="avi")
    write_groundtruth(tmp / "truth.h5", {k: sc.groundtruth[k] for k in TRUTH_KEYS if k in sc.groundtruth})
    (tmp / "spec.json").write_text(json.dumps(asdict(spec), indent=1, default=str))
    (tmp / "generator.txt").write_text(generator_fingerprint() + "\n")
    (tmp / "done").write_text("")
    tmp.rename(folder)
    return folder


# -------------------------------------------------------------------------------------------------- run
def poses_stage(pipeline: Path) -> str:
    """The stage whose poses a user gets: the one feeding ``evaluate``'s ``poses`` input (else the
    ``export/table`` or ``export/bvh`` stage's; else ``refine``), so that a stage added after the
    refiner (placement, chain selection) is measured too."""
    from keypose_flow.engine.spec import load_spec
    stages = load_spec(str(pipeline)).stages
    order = [stages["evaluate"]] if "evaluate" in stages else []
    order += [st for st in stages.values() if str(st.uses) in ("export/table", "export/bvh")]
    for st in order:
        src = (st.inputs or {}).get("poses") if isinstance(st.inputs, dict) else None
        if src:
            return str(src).split(".")[0]
    return "refine"


def run_pipeline(pipeline: Path, bundle: Path, cache: Path, manifest: Path, until: str = "refine",
                 stage_jobs: int = 1) -> tuple[int, str, float]:
    """``keypose-flow run PIPELINE --swap scene=source/video ... --until STAGE`` in a subprocess, its
    independent stages, and the per-frame work of a stage, ``stage_jobs`` at a time (``KEYPOSE_FLOW_JOBS``,
    ``KEYPOSE_FLOW_FRAME_JOBS``; 1: one core per scene)."""
    args = [sys.executable, "-m", "keypose_flow.cli", "run", str(pipeline), "--swap", "scene=source/video",
            "--set", f"scene.bundle={json.dumps(str(bundle))}", "--set", "scene.groundtruth=false",
            "--until", until, "--cache", str(cache), "--manifest", str(manifest)]
    t0 = time.perf_counter()
    n = str(max(1, int(stage_jobs)))
    env = {**os.environ, "KEYPOSE_FLOW_JOBS": n, "KEYPOSE_FLOW_FRAME_JOBS": n}
    p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, env=env)
    return p.returncode, (p.stdout + p.stderr)[-3000:], time.perf_counter() - t0


def _stage_artefact(manifest: dict, stage: str) -> dict | None:
    from keypose_flow.engine.h5store import read_artefact
    st = manifest.get("stages", {}).get(stage)
    if not st or st.get("status") == "failed" or not st.get("artefacts"):
        return None
    return read_artefact(next(iter(st["artefacts"].values())))


def resize_factor(manifest: dict) -> float:
    """The factor ``source/video`` resized the scene by (resized px / original px), read from the scene
    artefact's ``scale`` attribute (only the attribute: the frames are not loaded).

    Every pipeline has it, whatever its stages (``golf.yaml`` has no ``persons`` stage); a manifest whose
    scene artefact lacks it (older code) falls back on a ``persons`` artefact's ``scale``, else 1.
    """
    import h5py

    st = manifest.get("stages", {}).get("scene")
    if st and st.get("status") != "failed" and st.get("artefacts"):
        path = next(iter(st["artefacts"].values()))
        try:
            with h5py.File(path, "r") as f:
                if "scale" in f.attrs:
                    return float(f.attrs["scale"])
        except OSError:
            pass
    per = _stage_artefact(manifest, "persons")
    return float(per.get("scale", 1.0)) if per else 1.0


# ------------------------------------------------------------------------------------------------ score
def gait_phase(frames: np.ndarray, key_frames: np.ndarray, cycle: float = 27.5) -> np.ndarray:
    """Phase of frames within the truth's gait cycle, wrapped to [-0.5, 0.5).

    0 at a true key posture (left leg in front), ±0.5 half a cycle away (the mirror posture). Between
    two true key frames the cycle is their gap; before the first and after the last, the median gap
    (``cycle`` when the truth holds a single key frame).

    Parameters
    ----------
    frames : ndarray of shape (N,)
    key_frames : ndarray of shape (K,), increasing
    cycle : float
        Gait cycle in frames used with a single true key frame (1.1 s at 25 fps).

    Returns
    -------
    ndarray of shape (N,)
        NaN for all frames when the truth has no key frame.
    """
    kf = np.asarray(key_frames, float)
    f = np.asarray(frames, float)
    if len(kf) == 0:
        return np.full(len(f), np.nan)
    cyc = float(np.median(np.diff(kf))) if len(kf) >= 2 else float(cycle)
    i = np.clip(np.searchsorted(kf, f, side="right") - 1, -1, len(kf) - 1)
    ph = np.empty(len(f))
    for n, (fi, ii) in enumerate(zip(f, i)):
        if ii < 0:
            ph[n] = (fi - kf[0]) / cyc
        elif ii >= len(kf) - 1:
            ph[n] = (fi - kf[-1]) / cyc
        else:
            ph[n] = (fi - kf[ii]) / (kf[ii + 1] - kf[ii])
    return (ph + 0.5) % 1.0 - 0.5


def leg_order_agreement(pred: np.ndarray, gt: np.ndarray, names: list[str], valid: np.ndarray | None = None,
                        min_sep: float = LEG_SEP_M) -> tuple[float, int]:
    """Whether the recovered poses have the right leg in front: the output's own left/right, not the
    linker's choice (a refiner that swaps to the rival chain is judged by what it outputs).

    Per frame, the true walking direction is the normal of the true hip line (left hip minus right
    hip turned by -90° about z); the left-minus-right ankle vector of the truth and of the prediction
    are projected on it. Over the frames where the true ankles are at least ``min_sep`` apart along
    it (mid-stride, where the legs can be told apart) and the prediction is valid, the fraction whose
    signs agree.

    Parameters
    ----------
    pred, gt : ndarray of shape (T, M, 3)
        Predicted and true markers, metres, world frame (z up).
    names : list of str
        Marker names (``l_hip``, ``r_hip``, ``l_ankle``, ``r_ankle`` are used).
    valid : ndarray of shape (T,) of bool, optional
        Frames to judge (default: every frame with finite predicted ankles).
    min_sep : float
        Metres of true ankle separation along the walk for a frame to count.

    Returns
    -------
    agreement : float
        In [0, 1]: 1 the right leg order throughout, 0 the mirror throughout; NaN when no frame counts.
    n : int
        The number of frames judged.
    """
    ix = {n: i for i, n in enumerate(names)}
    g = np.asarray(gt, float)
    p = np.asarray(pred, float)
    hip = g[:, ix["l_hip"], :2] - g[:, ix["r_hip"], :2]
    fwd = np.stack([hip[:, 1], -hip[:, 0]], axis=1)
    fwd /= np.maximum(np.linalg.norm(fwd, axis=1, keepdims=True), 1e-9)
    s_gt = np.sum((g[:, ix["l_ankle"], :2] - g[:, ix["r_ankle"], :2]) * fwd, axis=1)
    s_pr = np.sum((p[:, ix["l_ankle"], :2] - p[:, ix["r_ankle"], :2]) * fwd, axis=1)
    use = (np.abs(s_gt) >= min_sep) & np.isfinite(s_pr)
    if valid is not None:
        use &= np.asarray(valid, bool)
    if not use.any():
        return float("nan"), 0
    return float(np.mean(np.sign(s_pr[use]) == np.sign(s_gt[use]))), int(use.sum())


def _hold_fill(markers: np.ndarray) -> np.ndarray:
    """Frames with non-finite markers take the nearest finite frame's markers."""
    m = np.asarray(markers, float).copy()
    ok = np.isfinite(m).all(axis=(1, 2))
    if not ok.any():
        return m
    idx = np.flatnonzero(ok)
    near = idx[np.clip(np.searchsorted(idx, np.arange(len(m))), 0, len(idx) - 1)]
    prev = idx[np.clip(np.searchsorted(idx, np.arange(len(m))) - 1, 0, len(idx) - 1)]
    t = np.arange(len(m))
    pick = np.where(np.abs(prev - t) <= np.abs(near - t), prev, near)
    return m[pick]


def score_scene(spec: SceneSpec, truth: dict, refine: dict | None, link: dict | None,
                warnings: list[str], registration: dict | None = None, scale: float = 1.0) -> dict:
    """Scores of one scene (see the module docstring), a flat dict of floats / strings.

    Besides the metrics, diagnostics of where it went wrong: ``track_err_m`` (mean ground distance of
    the retained detections to the true root at their frames), ``track_heading_deg`` (their median
    heading error: near 180° is a front/back flip), ``registration_err_m`` (the estimated ground
    homographies' error at the person) and ``cause`` (:func:`failure_cause`).
    """
    from keypose_flow.evaluation import heading_from_markers, mpjpe, root_errors, wrap_angle

    names = [str(n) for n in np.asarray(truth["marker_names"]).astype(str)]
    gt = np.asarray(truth["markers"], float)
    T = len(gt)
    out: dict = {"warnings": sorted(set(warnings)), "n_frames": T}
    if link is not None:
        out["n_keys"] = int(len(link.get("frame", [])))
        out["rival_gap"] = float(link.get("rival_score_gap", np.nan))
        fr = np.asarray(link.get("frame", []), int)
        if len(fr) and "ground_xy" in link and "heading" in link:
            # where the retained detections stand against the truth (a lost track: another place)
            xy = np.asarray(link["ground_xy"], float)
            out["track_err_m"] = float(np.mean(np.linalg.norm(xy - np.asarray(truth["root_pos"], float)[fr, :2],
                                                              axis=1)))
            hip = heading_from_markers(gt, names)
            dh = np.degrees(np.abs(wrap_angle(np.asarray(link["heading"], float) - hip[fr])))
            out["track_heading_deg"] = float(np.median(dh))
            if "R" in truth and "t" in truth:   # along the line of sight (depth) and across it
                Rf, tf = np.asarray(truth["R"], float)[fr], np.asarray(truth["t"], float)[fr]
                C = -np.einsum("kji,kj->ki", Rf, tf)[:, :2]
                g = np.asarray(truth["root_pos"], float)[fr, :2]
                d = (g - C) / np.maximum(np.linalg.norm(g - C, axis=1, keepdims=True), 1e-9)
                e = xy - g
                out["track_depth_m"] = float(np.mean(np.abs(np.sum(e * d, axis=1))))
                out["track_lateral_m"] = float(np.mean(np.abs(e[:, 0] * d[:, 1] - e[:, 1] * d[:, 0])))
    if registration is not None and "H_ground" in truth:
        from keypose_flow.camera import apply_homography
        X = np.asarray(truth["root_pos"], float)[:, None, :2]
        S = np.array([[scale, 0, 0.5 * scale - 0.5], [0, scale, 0.5 * scale - 0.5], [0, 0, 1.0]])  # resized scene
        back = apply_homography(np.linalg.inv(np.asarray(registration["H_ground"], float)),
                                apply_homography(S @ np.asarray(truth["H_ground"], float), X))
        out["registration_err_m"] = float(np.nanmean(np.linalg.norm(back - X, axis=-1)))
    if refine is None:
        out["status"] = "failed"
        out["cause"] = "failed"
        return out
    pred = np.asarray(refine["markers"], float)
    posed = np.isfinite(pred).all(axis=(1, 2))
    valid = np.asarray(refine.get("valid", np.ones(T, bool)), bool) & posed
    out["coverage"] = float(valid.mean())
    if refine.get("frame_kind") is not None:   # per-frame provenance: 0 refined, 1 interpolated, 2 held, 3 extrapolated
        fk = np.asarray(refine["frame_kind"]).astype(int)
        out["frame_kinds"] = {k: float(np.mean(fk == i)) for i, k in enumerate(("refined", "interpolated", "held",
                                                                                 "extrapolated"))}
    if not posed.any():
        out["status"] = "no_poses"
        out["cause"] = "failed"
        return out
    out["status"] = "ok"
    # every frame: frames without markers take the nearest posed frame's (what a user would see)
    filled = _hold_fill(pred)
    pr = _hold_fill(np.asarray(refine["root_pos"], float)[:, None, :])[:, 0]
    gr = np.asarray(truth["root_pos"], float)
    out["mpjpe_mm"] = mpjpe(filled, gt) * 1000.0
    out["mpjpe_rel_mm"] = mpjpe(filled, gt, relative=True) * 1000.0
    out["mpjpe_cov_mm"] = mpjpe(pred, gt, valid) * 1000.0 if valid.any() else float("nan")
    ph = heading_from_markers(filled, names)
    gh = heading_from_markers(gt, names)
    r = root_errors(pr[:, :2], gr[:, :2], ph, gh)
    out["root_dx_cm"] = r["root_dx_cm_mean"]
    out["root_dy_cm"] = r["root_dy_cm_mean"]
    out["heading_deg"] = r["heading_deg_mean"]
    if spec.activity == "walking":
        out.update(_depth_lateral(truth, pr, gr))
        kf = np.asarray(truth.get("key_frames", []), int)
        fr = np.asarray(link.get("frame", []), float) if link is not None else np.zeros(0)
        phase = gait_phase(fr, kf)
        lost = out.get("track_err_m", 0.0) > LOST_M
        link_mirror = None
        if len(fr) and np.isfinite(phase).any():
            # the linker's chain (a diagnostic: the refine stage may choose the rival chain)
            out["chain_phase"] = float(np.nanmedian(np.abs(phase)))
            out["keys_on_truth"] = float(np.mean(np.abs(phase) < 0.25))
            link_mirror = bool(out["chain_phase"] >= 0.25)
            out["link_mirror"] = link_mirror
        elif not len(fr):
            lost = True
        # the output's chain: which leg the recovered poses put in front
        agree, n_judged = leg_order_agreement(pred, gt, names, valid)
        out["legs_agree"] = agree
        out["legs_frames"] = n_judged
        if np.isfinite(agree):
            mirror = bool(agree < 0.5)
        else:
            mirror = bool(link_mirror)
        out["lost"] = bool(lost)
        out["chain_ok"] = bool(not mirror and not lost)
        out["mirror"] = bool(mirror and not lost)
        out["warned_lr"] = "left_right_ambiguous" in warnings
        out["silent_mirror"] = bool(out["mirror"] and not out["warned_lr"])
    else:
        out.update(_depth_lateral(truth, pr, gr))
        kf = np.asarray(truth.get("key_frames", []), int)
        kn = [str(n) for n in np.asarray(truth.get("key_names", [])).astype(str)]
        if link is not None and len(link.get("frame", [])) and len(kf):
            fr = np.asarray(link["frame"], int)
            for name, f_true in zip(kn, kf):
                out[f"{name}_err_frames"] = int(np.min(np.abs(fr - f_true)))
        if valid.any():
            first, last = np.flatnonzero(valid)[[0, -1]]
            out["covered"] = f"{first}-{last}/{T}"
    out["cause"] = failure_cause(out, spec.activity)
    return out


def _depth_lateral(truth: dict, pred_root: np.ndarray, gt_root: np.ndarray) -> dict:
    """Mean root error along the camera's horizontal line of sight (depth) and across it, cm, over all
    frames (the per-frame true cameras)."""
    if "R" not in truth or "t" not in truth:
        return {}
    R, t = np.asarray(truth["R"], float), np.asarray(truth["t"], float)
    C = -np.einsum("tji,tj->ti", R, t)[:, :2]
    d = gt_root[:, :2] - C
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    err = pred_root[:, :2] - gt_root[:, :2]
    dep = np.abs(np.sum(err * d, axis=1))
    lat = np.abs(err[:, 0] * d[:, 1] - err[:, 1] * d[:, 0])
    return {"depth_cm": float(np.mean(dep)) * 100.0, "lateral_cm": float(np.mean(lat)) * 100.0}


def failure_cause(r: dict, activity: str) -> str:
    """What dominates a scene's error, in the order checked.

    ``failed`` (the run failed or gave no pose), ``registration`` (ground error at the person above
    0.3 m), ``lost`` (the retained detections stand more than 0.75 m from the person on average: another
    place or a distractor; ``lost:depth`` when that error lies mostly along the camera's line of sight,
    more than twice the error across it: the person found, placed at the wrong distance), ``flip`` (their heading is off by more than 90°: front and back swapped),
    ``mirror`` (walking: the other leg in front), ``depth`` (the root's error along the line of sight
    above 10 cm for golf, 15 cm for walking, and larger than across it), ``placement`` (across it above
    that), ``pose`` (MPJPE above 120 mm otherwise), else ``ok``.
    """
    if r.get("status") != "ok":
        return "failed"
    if r.get("registration_err_m", 0.0) > 0.3:
        return "registration"
    if r.get("track_err_m", 0.0) > LOST_M or r.get("lost"):
        if r.get("track_depth_m", 0.0) > 2.0 * r.get("track_lateral_m", np.inf):
            return "lost:depth"
        return "lost"
    if r.get("track_heading_deg", 0.0) > 90.0:
        return "flip"
    if activity == "walking" and r.get("mirror"):
        return "mirror"
    limit = 10.0 if activity == "golf" else 15.0
    if r.get("depth_cm", 0.0) > limit and r.get("depth_cm", 0.0) > r.get("lateral_cm", 0.0):
        return "depth"
    if r.get("lateral_cm", 0.0) > limit:
        return "placement"
    if r.get("mpjpe_mm", 0.0) > 120.0:
        return "pose"
    return "ok"


#: a hypothesis is on the person in the image when its ground anchor lies within this fraction of the
#: person's true height of the image point under her true root (both axes)
ON_PERSON_H = 0.3
#: a person box follows her in a frame when its IoU with her true box is at least this
PERSON_IOU = 0.3
#: a stage "holds" her when at least this fraction of its frames (retained detections) is on her
STAGE_HOLDS = 0.5


def _true_boxes(truth: dict) -> np.ndarray:
    """The person's true box per frame, (T, 4) (u0, v0, u1, v1) original pixels, NaN where not seen."""
    tb = np.asarray(truth.get("person_box", np.zeros((0, 4))), float).reshape(-1, 4).copy()
    tb[~((tb[:, 2] > tb[:, 0]) & (tb[:, 3] > tb[:, 1]))] = np.nan
    return tb


def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-row IoU of two (N, 4) box arrays (NaN rows give 0)."""
    iw = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0, None)
    ih = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0, None)
    inter = iw * ih
    area = lambda x: (x[:, 2] - x[:, 0]) * (x[:, 3] - x[:, 1])  # noqa: E731
    iou = inter / np.maximum(area(a) + area(b) - inter, 1e-9)
    return np.where(np.isfinite(iou), iou, 0.0)


def _true_ground_px(truth: dict, tb: np.ndarray) -> np.ndarray:
    """The image point under the person's true root per frame, (T, 2) original pixels: the truth's ground
    homographies applied to the root's ground position (the bottom centre of her true box without them);
    NaN where she is not seen."""
    from keypose_flow.camera import apply_homography

    if "H_ground" in truth and "root_pos" in truth and len(truth["H_ground"]) == len(tb):
        X = np.asarray(truth["root_pos"], float)[:, None, :2]
        g = apply_homography(np.asarray(truth["H_ground"], float), X)[:, 0]
    else:
        g = np.stack([0.5 * (tb[:, 0] + tb[:, 2]), tb[:, 3]], axis=1)
    g[~np.isfinite(tb).all(axis=1)] = np.nan
    return g


def _anchor_offsets(hyp: dict, idx: np.ndarray, tb: np.ndarray, ground: np.ndarray,
                    scale: float) -> tuple[np.ndarray, ...]:
    """Ground anchors of hypotheses ``idx`` against the image point under the person's true root in their
    frame (``ground`` (T, 2)), in units of her true height (her box's, ``tb`` (T, 4)): (frame, du, dv,
    dh), dv < 0 above the true point, dh the template height's relative error.

    The anchors ``u, v`` and ``height_px`` are in the scene's (resized) pixels, the truth in the original
    video's: original = (scene + 0.5) / scale - 0.5.
    """
    fr = np.asarray(hyp["frame"], int)[idx]
    ok = (fr >= 0) & (fr < len(tb))
    fr = fr[ok]
    idx = np.asarray(idx)[ok]
    u = (np.asarray(hyp["u"], float)[idx] + 0.5) / scale - 0.5
    v = (np.asarray(hyp["v"], float)[idx] + 0.5) / scale - 0.5
    hp = np.asarray(hyp["height_px"], float)[idx] / scale
    h = tb[fr, 3] - tb[fr, 1]
    du = (u - ground[fr, 0]) / h
    dv = (v - ground[fr, 1]) / h
    return fr, du, dv, hp / h - 1.0


def _on_person(du: np.ndarray, dv: np.ndarray) -> np.ndarray:
    return (np.abs(du) <= ON_PERSON_H) & (np.abs(dv) <= ON_PERSON_H)


def stage_trace(truth: dict, scale: float = 1.0, persons: dict | None = None, detect: dict | None = None,
                on_track: dict | None = None, link: dict | None = None, init: dict | None = None,
                place: dict | None = None) -> dict:
    """Where along the chain of stages the person is still held, from the truth in the *image* (so that a
    lost track is told apart from a ground point that is off): a diagnostic of a scene, no score.

    Parameters
    ----------
    truth : dict
        The scene's ``truth.h5`` (``person_box`` (T, 4) original pixels, ``root_pos``, ``R``, ``t``).
    scale : float
        ``source/video``'s resize (scene px / original px).
    persons, detect, on_track, link, init, place : dict, optional
        The artefacts of those stages (absent stages are skipped: golf has no ``persons`` / ``on_track``).

    Returns
    -------
    dict
        ``persons_on``: fraction of the frames she is seen in whose person box overlaps her true box
        (IoU >= :data:`PERSON_IOU`); ``detect_on`` / ``filter_on``: fraction of those frames with a
        hypothesis of the detector / of the person-track filter on her (ground anchor within
        :data:`ON_PERSON_H` of her height of the image point under her true root, both axes);
        ``link_on``: fraction of the retained detections on her; ``link_off`` and ``link_off_blame``:
        how many are off her and the stage that no longer had her at most of their frames;
        ``anchor_dv`` / ``anchor_dh``: median vertical offset of the ground anchors of those on her from
        the point under her root (fraction of her height, < 0 above it: placed too far) and median
        relative error of their template heights; ``track_on_err_m``: their mean ground error, metres;
        ``init_depth_cm`` / ``place_depth_cm`` (``*_lateral_cm``): the root's mean error along (across)
        the line of sight after the initialiser and the placement stage.
    """
    out: dict = {}
    tb = _true_boxes(truth)
    seen = np.isfinite(tb).all(axis=1)
    if not len(tb) or not seen.any():
        return out
    ground = _true_ground_px(truth, tb)
    persons_ok = None    # per frame: the person box on her (frames she is not seen in count as on)
    if persons is not None and "boxes" in persons:
        pb = np.asarray(persons["boxes"], float).reshape(-1, 4)
        n = min(len(pb), len(tb))
        persons_ok = ~seen.copy()
        persons_ok[:n] |= _iou(pb[:n], tb[:n]) >= PERSON_IOU
        out["persons_on"] = float(np.mean(persons_ok[seen]))
    on_frames: dict[str, np.ndarray] = {}   # per stage, per frame: a hypothesis on her
    for key, hyp in (("detect_on", detect), ("filter_on", on_track)):
        if hyp is None or "u" not in hyp:
            continue
        idx = np.arange(len(np.asarray(hyp["frame"])))
        fr, du, dv, _ = _anchor_offsets(hyp, idx, tb, ground, scale)
        f_on = np.zeros(len(tb), bool)
        f_on[fr[_on_person(du, dv)]] = True
        on_frames[key] = f_on
        out[key] = float(np.mean(f_on[seen]))
    hyp = on_track if on_track is not None else detect
    if link is not None and hyp is not None and "u" in hyp and len(np.asarray(link.get("hypothesis", []))):
        hi = np.asarray(link["hypothesis"], int)
        lf = np.asarray(link["frame"], int)
        use = (hi >= 0) & (hi < len(np.asarray(hyp["frame"]))) & (lf >= 0) & (lf < len(tb))
        fr, du, dv, dh = _anchor_offsets(hyp, hi[use], tb, ground, scale)
        fin = np.isfinite(du) & np.isfinite(dv)
        if fin.any():
            on = _on_person(du[fin], dv[fin])
            out["link_on"] = float(np.mean(on))
            if on.any():
                out["anchor_dv"] = float(np.median(dv[fin][on]))
                out["anchor_dh"] = float(np.median(dh[fin][on]))
                if "ground_xy" in link:   # the ground error of the retained detections on her only
                    xy = np.asarray(link["ground_xy"], float)[use][fin][on]
                    root = np.asarray(truth["root_pos"], float)[fr[fin][on], :2]
                    out["track_on_err_m"] = float(np.mean(np.linalg.norm(xy - root, axis=1)))
            if (~on).any():
                # each retained detection off her: the first stage that no longer had her in its frame
                # (the filter's hypotheses, the detector's, the person box the detector searched near)
                blame: dict[str, int] = {}
                for f in fr[fin][~on]:
                    if on_frames.get("filter_on", on_frames.get("detect_on", np.ones(len(tb), bool)))[f]:
                        b = "link"
                    elif persons_ok is not None and not persons_ok[f]:
                        b = "persons"
                    elif "filter_on" in on_frames and on_frames.get("detect_on", np.zeros(len(tb), bool))[f]:
                        b = "filter"
                    else:
                        b = "detect"
                    blame[b] = blame.get(b, 0) + 1
                out["link_off"] = int((~on).sum())
                out["link_off_blame"] = max(blame, key=lambda k: (blame[k], k == "link"))
    gr = np.asarray(truth["root_pos"], float)
    for key, poses in (("init_depth_cm", init), ("place_depth_cm", place)):
        if poses is None or "root_pos" not in poses:
            continue
        pr = np.asarray(poses["root_pos"], float)
        if pr.shape != gr.shape or not np.isfinite(pr).all(axis=1).any():
            continue
        dl = _depth_lateral(truth, _hold_fill(pr[:, None, :])[:, 0], gr)
        if "depth_cm" in dl:
            out[key] = dl["depth_cm"]
            out[key.replace("depth", "lateral")] = dl["lateral_cm"]
    return out


def error_enters(r: dict, activity: str) -> str:
    """The first stage along the chain where the scene goes wrong (``-``: nowhere), from
    :func:`stage_trace`'s fields and the scores.

    In order: ``failed:<stage>`` (the run failed there); then, when fewer than half the retained
    detections are on her in the image (or the few off her make the track's ground error), the stage
    that lost her at most of their frames: ``link`` (the filter still had a hypothesis on her there: the
    linker chose another), ``persons`` (the person box was off her: the detector and the filter looked
    elsewhere), ``filter`` (the detector had her, the person-track filter dropped it), ``detect`` (no
    hypothesis on her); ``registration`` (ground error at her above 0.3 m); ``anchor`` (the detections
    are on her in the image but their ground points stand more than 0.75 m from her: the anchor's row or
    the template's size, see ``anchor_dv`` / ``anchor_dh``); ``view`` (the retained detections' heading
    off by more than 90°: front and back); ``chain`` (walking: the other leg in front); ``place`` /
    ``init`` (the output's depth off by more than 10 cm golf / 15 cm walking, and already so after the
    placement stage, else the initialiser when there is none; then the same across the line of sight);
    ``refine`` (the depth went wrong in the
    refiner, or MPJPE above 120 mm). A later stage may repair an early error (the placement stage
    re-derives the depth an ``anchor`` error puts off).
    """
    if r.get("status") != "ok":
        return "failed:" + str(r.get("failed_stage") or "?")
    far = r.get("track_err_m", 0.0) > LOST_M
    if "link_on" in r and (r["link_on"] < STAGE_HOLDS or
                           (far and r.get("link_off", 0) and r.get("track_on_err_m", np.inf) <= LOST_M)):
        # the retained detections are off her (most of them, or the few that make the ground error)
        return str(r.get("link_off_blame", "link"))
    if r.get("registration_err_m", 0.0) > 0.3:
        return "registration"
    if far:
        return "anchor" if "link_on" in r else "lost"
    if r.get("lost"):       # walking: no retained detection at all
        return "link"
    if r.get("track_heading_deg", 0.0) > 90.0:
        return "view"
    if activity == "walking" and r.get("mirror"):
        return "chain"
    limit = 10.0 if activity == "golf" else 15.0
    if r.get("depth_cm", 0.0) > limit:
        for key, name in (("place_depth_cm", "place"), ("init_depth_cm", "init")):
            if key in r:
                return name if r[key] > limit else "refine"
        return "refine"
    if r.get("lateral_cm", 0.0) > limit:
        for key, name in (("place_lateral_cm", "place"), ("init_lateral_cm", "init")):
            if key in r:
                return name if r[key] > limit else "refine"
        return "refine"
    if r.get("mpjpe_mm", 0.0) > 120.0:
        return "refine"
    return "-"


def _stage_of_kind(manifest: dict, kind: str) -> str | None:
    """The first stage of the run whose plugin is of ``kind`` (``persons``, ``detector``, ...)."""
    for sid, st in manifest.get("stages", {}).items():
        if str(st.get("plugin", "")).split("/")[0] == kind:
            return sid
    return None


def trace_manifest(manifest: dict, truth: dict, scale: float) -> dict:
    """:func:`stage_trace` of a stored run: its stages found by plugin kind (``persons/*``,
    ``detector/*``, ``filter/*``: the hypotheses the linker reads when present, ``linker/*``,
    ``initializer/*``, ``placement/*``); a stage missing or failed is skipped."""
    arts = {}
    for key, kind in (("persons", "persons"), ("detect", "detector"), ("on_track", "filter"), ("link", "linker"),
                      ("init", "initializer"), ("place", "placement")):
        sid = _stage_of_kind(manifest, kind)
        arts[key] = _stage_artefact(manifest, sid) if sid else None
    try:
        return stage_trace(truth, scale, **arts)
    except (KeyError, ValueError, IndexError) as e:  # a diagnostic must never lose the scene's scores
        return {"trace_error": f"{type(e).__name__}: {e}"[:200]}


def chain_choice(manifest: dict) -> dict:
    """The refine stage's chain decision from its ``chains`` record: ``{"chain_choice": "kept" | "mirror" |
    "shifted", "chain_margin": nats per frame}``; empty when the run has none (older code, golf)."""
    for st in manifest.get("stages", {}).values():
        for d in st.get("diagnostics", []):
            if d.get("code") == "chains":
                m = _CHAINS.search(str(d.get("message", "")))
                if m:
                    return {"chain_choice": m["choice"], "chain_margin": float(m["margin"])}
    return {}


def _find_scene_folder(spec: SceneSpec, scenes_dir: Path, code_fp: str) -> Path | None:
    """The folder holding a stored run of ``code_fp`` for this scene: this harness's folder, else any
    ``<name>-*`` folder of an older key scheme whose ``spec.json`` is this spec (``--rescore`` of runs
    made by an older harness)."""
    own = scene_folder(spec, scenes_dir)
    if (own / f"manifest-{code_fp}.json").is_file():
        return own
    want = json.loads(json.dumps(asdict(spec), default=str))
    for d in sorted(Path(scenes_dir).glob(f"{spec.name}-*")):
        if (d / f"manifest-{code_fp}.json").is_file() and (d / "spec.json").is_file():
            if json.loads((d / "spec.json").read_text()) == want:
                return d
    return None


def measure_scene(spec: SceneSpec, cache: Path, mocap_dir: str, pipeline: Path, code_fp: str,
                  rerun: bool = False, rescore: bool = False, rerender: bool = False, stage_jobs: int = 1) -> dict:
    """Render (once), run the pipeline (engine-cached) and score one scene; the scores are cached.

    ``rerun`` ignores the cached scores; ``rescore`` scores again from the run manifest of the code
    ``code_fp`` (``manifest-<code>.json`` in the scene folder) without rendering or running, and
    writes no cached score (the scores of a rescore are printed, and written by ``--json``).
    """
    from keypose_flow.scenes.bundle import read_groundtruth

    res_dir = cache / "stress" / "results"
    res_key = hashlib.sha1((code_fp + "|score|" + SCORE_VERSION).encode()).hexdigest()[:12]
    res_path = res_dir / f"{spec.name}-{spec.key()}-{res_key}.json"
    if res_path.is_file() and not (rerun or rescore or rerender):
        out = json.loads(res_path.read_text())
        out["cached"] = True
        return out
    t0 = time.perf_counter()
    if rescore:   # never render or run: only what a previous run left
        folder = _find_scene_folder(spec, cache / "stress" / "scenes", code_fp)
        if folder is None:
            return {"name": spec.name, "split": spec.split, "status": "not_run", "warnings": []}
    else:
        folder = render_scene(spec, cache / "stress" / "scenes", mocap_dir, rerender=rerender)
    t_render = time.perf_counter() - t0
    man_path = folder / f"manifest-{code_fp}.json"
    rc_path = folder / f"rc-{code_fp}.json"
    if rescore:
        until = "refine"
        if rc_path.is_file():
            prev = json.loads(rc_path.read_text())
            rc, text, wall = prev["rc"], prev["text"], prev["wall"]
            until = prev.get("poses_stage", "refine")
        else:   # a manifest of an older harness: the run succeeded when refine has an artefact
            st = json.loads(man_path.read_text()).get("stages", {}).get("refine", {})
            rc, text, wall = (0, "", 0.0) if st.get("status") in ("ran", "hit") else (1, "refine did not run", 0.0)
    else:
        until = poses_stage(pipeline)
        rc, text, wall = run_pipeline(pipeline, folder / "bundle", cache, man_path, until, stage_jobs)
        rc_path.write_text(json.dumps({"rc": rc, "text": text, "wall": wall, "poses_stage": until}))
    manifest = json.loads(man_path.read_text()) if man_path.is_file() else {"stages": {}}
    warnings = [d["code"] for st in manifest.get("stages", {}).values() for d in st.get("diagnostics", [])]
    chains = chain_choice(manifest)
    truth = read_groundtruth(folder / "truth.h5")
    refine = _stage_artefact(manifest, until) if rc == 0 else None
    link = _stage_artefact(manifest, "link")
    reg = _stage_artefact(manifest, "registration")
    scale = resize_factor(manifest)
    out = score_scene(spec, truth, refine, link, warnings, reg, scale)
    out.update(chains)
    out.update(trace_manifest(manifest, truth, scale))
    if rc != 0:
        failed = [sid for sid, st in manifest.get("stages", {}).items() if st.get("status") == "failed"]
        out["status"] = "failed"
        out["cause"] = "failed"
        out["failed_stage"] = failed[0] if failed else ""
        out["error"] = (f"{failed[0]}: " if failed else "") + text.strip().splitlines()[-1][:300] if text.strip() else "?"
    out["enters"] = error_enters(out, spec.activity)
    out.update(name=spec.name, split=spec.split, trial=spec.trial, camera=spec.camera, direction=spec.direction,
               person_px=spec.person_px, elevation_deg=spec.elevation_deg, distance=spec.distance,
               render_s=round(t_render, 1), run_s=round(wall, 1), scene_dir=str(folder), code=code_fp,
               poses_stage=until)
    if not rescore:
        res_dir.mkdir(parents=True, exist_ok=True)
        res_path.write_text(json.dumps(out, indent=1, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
    out["cached"] = False
    return out


def _measure_args(a):
    spec, cache, mocap, pipeline, code_fp, rerun, rescore, rerender, stage_jobs = a
    try:
        return measure_scene(spec, cache, mocap, pipeline, code_fp, rerun, rescore, rerender, stage_jobs)
    except Exception as e:  # one scene's crash must not lose the others
        return {"name": spec.name, "split": spec.split, "trial": spec.trial, "camera": spec.camera,
                "direction": spec.direction, "person_px": spec.person_px, "elevation_deg": spec.elevation_deg,
                "distance": spec.distance, "status": "failed", "cause": "failed", "enters": "failed:harness",
                "error": f"{type(e).__name__}: {e}"[:300], "warnings": []}


# ---------------------------------------------------------------------------------------------- report
WALK_COLS = [("name", "scene", "s"), ("split", "split", "s"), ("chain", "chain", "s"),
             ("mpjpe_mm", "MPJPE mm", ".1f"), ("mpjpe_rel_mm", "rel mm", ".1f"),
             ("mpjpe_cov_mm", "MPJPE cov mm", ".1f"), ("root_dx_cm", "|ΔX| cm", ".1f"),
             ("root_dy_cm", "|ΔY| cm", ".1f"), ("depth_cm", "depth cm", ".1f"), ("heading_deg", "head °", ".1f"),
             ("coverage", "cov", ".2f"), ("track_err_m", "track m", ".2f"), ("cause", "cause", "s"), ("enters", "enters", "s"),
             ("trace", "trace P/D/F/L dv dh g place", "s"), ("warn", "warnings", "s")]
GOLF_COLS = [("name", "scene", "s"), ("split", "split", "s"), ("mpjpe_mm", "MPJPE all mm", ".1f"),
             ("mpjpe_cov_mm", "MPJPE cov mm", ".1f"), ("coverage", "cov", ".2f"), ("covered", "frames", "s"),
             ("kinds", "r/i/h/x", "s"),
             ("depth_cm", "depth cm", ".1f"), ("lateral_cm", "lat cm", ".1f"), ("heading_deg", "head °", ".1f"),
             ("keys", "key err (a/t/f)", "s"), ("track_err_m", "track m", ".2f"), ("cause", "cause", "s"),
             ("enters", "enters", "s"), ("trace", "trace D/L dv dh g init", "s"), ("warn", "warnings", "s")]
#: warnings not worth a column (informational)
QUIET = {"not_test_trial", "chains", "metrics"}
_CHAINS = re.compile(r"refined the '(?P<choice>\w+)' chain: margin (?P<margin>[-+0-9.eE]+|nan)")


def _cell(r: dict, key: str, fmt: str) -> str:
    if key == "chain":
        if r.get("status") != "ok":
            return r.get("status", "?")
        what = ("ok" if r.get("chain_ok") else "lost" if r.get("lost") else
                "MIRROR (warned)" if r.get("warned_lr") else "MIRROR silent")
        agree = r.get("legs_agree")
        if agree is not None and np.isfinite(agree):
            what += f" legs {agree:.2f}"
        what += f" link {r['chain_phase']:.2f}" if "chain_phase" in r else ""
        if r.get("chain_choice"):
            what += f" chose {r['chain_choice']} {r.get('chain_margin', float('nan')):.2f}"
        return what
    if key == "warn":
        w = [x for x in r.get("warnings", []) if x not in QUIET]
        return ", ".join(w) + ((" ERR " + r["error"][:60]) if r.get("error") else "")
    if key == "trace":
        return trace_cell(r)
    if key == "keys":
        return "/".join(str(r.get(f"{k}_err_frames", "—")) for k in ("address", "top", "finish"))
    if key == "kinds":
        fk = r.get("frame_kinds")
        return "—" if not fk else "/".join(f"{fk.get(k, 0.0):.2f}" for k in ("refined", "interpolated", "held",
                                                                              "extrapolated"))
    v = r.get(key)
    if v is None:
        return "—"
    if fmt == "s":
        return str(v)
    try:
        return format(float(v), fmt)
    except (TypeError, ValueError):
        return str(v)


def trace_cell(r: dict) -> str:
    """:func:`stage_trace`'s fields in one cell: the fractions on the person of the person track (P),
    the detector's (D) and the filter's (F) hypotheses and the retained detections (L), the retained
    anchors' vertical offset (dv, of her height, < 0 above the point under her root) and height error
    (dh), their ground error (g, m, the retained detections on her only), and the depth after placement (cm; ``init`` without a placement stage); ``—`` without any."""
    parts = [f"{r[k]:.2f}" for k in ("persons_on", "detect_on", "filter_on", "link_on") if k in r]
    if not parts and "trace_error" not in r:
        return "—"
    out = "/".join(parts)
    if "anchor_dv" in r:
        out += f" dv {r['anchor_dv']:+.2f} dh {r.get('anchor_dh', float('nan')):+.2f}"
    if "track_on_err_m" in r:
        out += f" g {r['track_on_err_m']:.2f}"
    for k in ("place_depth_cm", "init_depth_cm"):
        if k in r:
            out += f" {k.split('_')[0]} {r[k]:.0f}"
            break
    if "trace_error" in r:
        out += " (trace: " + r["trace_error"][:40] + ")"
    return out.strip()


def _md(text: str) -> str:
    """A Markdown table cell: pipes escaped (``|ΔX|``)."""
    return str(text).replace("|", "\\|")


def table(rows: list[dict], activity: str, markdown: bool = False) -> str:
    cols = WALK_COLS if activity == "walking" else GOLF_COLS
    head = [c[1] for c in cols]
    body = [[_cell(r, k, f) for k, _, f in cols] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(_md(h) for h in head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(_md(c) for c in b) + " |" for b in body]
        return "\n".join(lines)
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w[i]) for i, h in enumerate(head))]
    lines += ["  ".join(b[i].ljust(w[i]) for i in range(len(head))) for b in body]
    return "\n".join(lines)


def _dist(vals: list[float]) -> tuple[float, float, float]:
    """Median, 90th percentile and worst; failures (NaN) count as infinitely bad."""
    v = np.array([np.inf if (x is None or not np.isfinite(x)) else x for x in vals], float)
    if len(v) == 0:
        return (float("nan"),) * 3
    return float(np.percentile(v, 50, method="lower" if np.isinf(v).any() else "linear")), \
        float(np.percentile(v, 90, method="higher" if np.isinf(v).any() else "linear")), float(v.max())


def _mean(vals: list) -> float:
    """Mean; a failure (None / NaN) makes it infinite; NaN when empty."""
    v = np.array([np.inf if (x is None or not np.isfinite(x)) else x for x in vals], float)
    return float(v.mean()) if len(v) else float("nan")


def targets(dist: dict, activity: str) -> list[tuple[str, str, str, bool]]:
    """The issue's "Must show" targets on the test-trial scenes: (what, measured, target, met) rows.

    Walking (#15): chain correct in >= 95 % of the scenes, 0 silent mirrors, MPJPE (every frame) median
    <= 80 mm, 90th percentile <= 130 mm, worst <= 200 mm. Golf (#17): MPJPE over all frames <= 80 mm
    (the mean over the test scenes), coverage 1.00 (every scene), depth error <= 5 cm (mean).
    Empty when there is no test-trial scene.
    """
    d = dist.get("test")
    if not d:
        return []
    f = (lambda x: "fail" if np.isinf(x) else f"{x:.1f}")
    if activity == "walking":
        t = WALK_TARGETS
        frac = d["chain_correct"] / d["n"]
        med, p90, worst = d["mpjpe_mm"]
        return [("chain correct", f"{d['chain_correct']}/{d['n']} ({100 * frac:.0f} %)",
                 f">= {100 * t['chain_correct_frac']:.0f} %", frac >= t["chain_correct_frac"]),
                ("silent mirrors", str(d["silent_mirrors"]), f"{t['silent_mirrors']}",
                 d["silent_mirrors"] <= t["silent_mirrors"]),
                ("MPJPE median mm", f(med), f"<= {t['mpjpe_median']:.0f}", med <= t["mpjpe_median"]),
                ("MPJPE p90 mm", f(p90), f"<= {t['mpjpe_p90']:.0f}", p90 <= t["mpjpe_p90"]),
                ("MPJPE worst mm", f(worst), f"<= {t['mpjpe_worst']:.0f}", worst <= t["mpjpe_worst"])]
    t = GOLF_TARGETS
    return [("MPJPE all frames mean mm", f(d["mpjpe_mean"]), f"<= {t['mpjpe_mean']:.0f}",
             d["mpjpe_mean"] <= t["mpjpe_mean"]),
            ("coverage min", f"{d['coverage_min']:.2f}", f">= {t['coverage_min']:.2f}",
             d["coverage_min"] >= t["coverage_min"]),
            ("depth mean cm", f(d["depth_mean"]), f"<= {t['depth_mean']:.0f}", d["depth_mean"] <= t["depth_mean"])]


def targets_text(dist: dict, activity: str, markdown: bool = False) -> str:
    rows = targets(dist, activity)
    if not rows:
        return "targets: no test-trial scene measured"
    issue = "#15" if activity == "walking" else "#17"
    if markdown:
        return "\n".join([f"| test-trial target ({issue}) | measured | target | met |", "|---|---|---|---|"] +
                          [f"| {_md(a)} | {_md(b)} | {_md(c)} | {'yes' if ok else 'NO'} |" for a, b, c, ok in rows])
    return "\n".join([f"targets of {issue} on the test-trial scenes ({dist['test']['n']}):"] +
                     [f"    {a:<26} {b:>14}   target {c:<8} {'met' if ok else 'NOT MET'}" for a, b, c, ok in rows])


def elevation_table(rows: list[dict], markdown: bool = False) -> str:
    """Golf per camera elevation (5-15, 15-25, 25-35°), test and train scenes apart: n, MPJPE over all
    frames (mean, median, worst), coverage (mean, min), depth error (mean), causes."""
    head = ["split", "elevation °", "n", "MPJPE all mean mm", "median", "worst", "coverage mean", "min",
            "depth mean cm", "causes"]
    f = (lambda x: "fail" if np.isinf(x) else "—" if np.isnan(x) else f"{x:.1f}")
    body = []
    for split in ("test", "train"):
        groups: dict[str, list[dict]] = {}
        for r in rows:
            if r.get("split") == split:
                groups.setdefault(_bin(float(r.get("elevation_deg", 0)), (5, 15, 25, 35)), []).append(r)
        for val in sorted(groups, key=lambda v: float(v.split("-")[0]) if v[0].isdigit() else 1e9):
            rs = groups[val]
            mp = [r.get("mpjpe_mm") if r.get("status") == "ok" else None for r in rs]
            med, _, worst = _dist(mp)
            cov = [r.get("coverage", 0.0) if r.get("status") == "ok" else 0.0 for r in rs]
            causes: dict[str, int] = {}
            for r in rs:
                causes[r.get("cause", "?")] = causes.get(r.get("cause", "?"), 0) + 1
            body.append([split, val, str(len(rs)), f(_mean(mp)), f(med), f(worst), f"{np.mean(cov):.2f}",
                         f"{np.min(cov):.2f}",
                         f(_mean([r.get("depth_cm") if r.get("status") == "ok" else None for r in rs])),
                         ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]))])
    return _grid(head, body, markdown)


def _grid(head: list[str], body: list[list[str]], markdown: bool) -> str:
    if markdown:
        return "\n".join(["| " + " | ".join(_md(h) for h in head) + " |", "|" + "---|" * len(head)] +
                         ["| " + " | ".join(_md(c) for c in b) + " |" for b in body])
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    return "\n".join(["  ".join(h.ljust(w[i]) for i, h in enumerate(head))] +
                     ["  ".join(b[i].ljust(w[i]) for i in range(len(head))) for b in body])


def compare_text(rows: list[dict], base_rows: list[dict], activity: str, markdown: bool = False) -> str:
    """Per scene, this run beside a baseline run (a ``--json`` file of another commit): chain (walking),
    MPJPE over every frame, its change, depth error and cause, then and now, and where the error enters
    now (:func:`error_enters`); scenes of one run only are left out."""
    base = {r["name"]: r for r in base_rows}
    head = ["scene", "split"] + (["chain then", "chain now"] if activity == "walking" else []) + \
        ["MPJPE then mm", "MPJPE now mm", "Δ mm", "depth then cm", "depth now cm", "cause then", "cause now",
         "enters now"]
    body = []
    for r in rows:
        b = base.get(r.get("name"))
        if b is None:
            continue
        now, then = r.get("mpjpe_mm"), b.get("mpjpe_mm")
        ok = r.get("status") == "ok" and b.get("status") == "ok" and now is not None and then is not None
        line = [r["name"], str(r.get("split", ""))]
        if activity == "walking":
            line += [_cell(b, "chain", "s").split(" legs")[0].split(" link")[0],
                     _cell(r, "chain", "s").split(" legs")[0].split(" link")[0]]
        line += [_cell(b, "mpjpe_mm", ".1f"), _cell(r, "mpjpe_mm", ".1f"),
                 f"{now - then:+.1f}" if ok else "—", _cell(b, "depth_cm", ".1f"), _cell(r, "depth_cm", ".1f"),
                 str(b.get("cause", "?")), str(r.get("cause", "?")), str(r.get("enters", "—"))]
        body.append(line)
    return _grid(head, body, markdown)


def auto_jobs(load1: float, ncpu: int) -> int:
    """Scenes to measure at once on a shared machine: the cores left idle by the 1-minute load
    average (at least 1, at most ``ncpu``)."""
    return int(max(1, min(ncpu, math.floor(ncpu - load1 + 0.5))))


def distributions(rows: list[dict], activity: str) -> dict:
    """Per split ('train', 'test'): n, failures, and (median, p90, worst) of each metric; walking adds
    the chain-correct rate and the silent mirrors."""
    out = {}
    metrics = (["mpjpe_mm", "mpjpe_rel_mm", "mpjpe_cov_mm", "root_dx_cm", "root_dy_cm", "heading_deg"]
               if activity == "walking" else ["mpjpe_mm", "mpjpe_cov_mm", "depth_cm", "heading_deg"])
    for split in ("train", "test"):
        rs = [r for r in rows if r.get("split") == split]
        if not rs:
            continue
        d = {"n": len(rs), "failed": sum(r.get("status") != "ok" for r in rs)}
        causes: dict[str, int] = {}
        for r in rs:
            c = r.get("cause") or failure_cause(r, activity)
            causes[c] = causes.get(c, 0) + 1
        d["causes"] = dict(sorted(causes.items(), key=lambda kv: -kv[1]))
        enters: dict[str, int] = {}
        for r in rs:
            if r.get("enters"):
                enters[r["enters"]] = enters.get(r["enters"], 0) + 1
        if enters:
            d["enters"] = dict(sorted(enters.items(), key=lambda kv: -kv[1]))
        for m in metrics:
            d[m] = _dist([r.get(m) if r.get("status") == "ok" else None for r in rs])
        if activity == "walking":
            ok = [r for r in rs if r.get("status") == "ok"]
            d["chain_correct"] = sum(bool(r.get("chain_ok")) for r in ok)
            d["mirror_warned"] = sum(bool(r.get("mirror")) and bool(r.get("warned_lr")) for r in ok)
            d["silent_mirrors"] = sum(bool(r.get("silent_mirror")) for r in ok)
            d["lost"] = sum(bool(r.get("lost")) for r in ok)
            d["false_alarms"] = sum(bool(r.get("chain_ok")) and bool(r.get("warned_lr")) for r in ok)
        else:
            cov = [r.get("coverage", 0.0) if r.get("status") == "ok" else 0.0 for r in rs]
            d["coverage_mean"] = float(np.mean(cov))
            d["coverage_min"] = float(np.min(cov))
        # means (a failure makes them infinite): the golf targets are means over the test swings
        d["mpjpe_mean"] = _mean([r.get("mpjpe_mm") if r.get("status") == "ok" else None for r in rs])
        if activity == "golf":
            d["depth_mean"] = _mean([r.get("depth_cm") if r.get("status") == "ok" else None for r in rs])
        out[split] = d
    return out


def _bin(v: float, edges: tuple) -> str:
    for lo, hi in zip(edges[:-1], edges[1:]):
        if lo <= v < hi or (v == hi == edges[-1]):
            return f"{lo:g}-{hi:g}"
    return "?"


def breakdown(rows: list[dict], activity: str) -> list[tuple[str, str, dict]]:
    """Per factor value (all splits together): n, chain-correct count (walking), median MPJPE over all
    frames (failures as infinite) and the most frequent cause. Returns (factor, value, stats) rows."""
    if activity == "walking":
        factors = {"camera": lambda r: r.get("camera"), "direction": lambda r: r.get("direction"),
                   "person px": lambda r: _bin(float(r.get("person_px", 0)), (60, 100, 150, 250))}
    else:
        factors = {"elevation °": lambda r: _bin(float(r.get("elevation_deg", 0)), (5, 15, 25, 35)),
                   "distance m": lambda r: _bin(float(r.get("distance", 0)), (4, 5.5, 7, 9)),
                   "facing": lambda r: r.get("direction")}
    out = []
    for fname, f in factors.items():
        groups: dict[str, list[dict]] = {}
        for r in rows:
            groups.setdefault(str(f(r)), []).append(r)
        for val in sorted(groups):
            rs = groups[val]
            st = {"n": len(rs), "mpjpe_median": _dist([r.get("mpjpe_mm") if r.get("status") == "ok" else None
                                                       for r in rs])[0]}
            if activity == "walking":
                st["chain_correct"] = sum(bool(r.get("chain_ok")) for r in rs)
            else:
                st["coverage_mean"] = float(np.mean([r.get("coverage", 0.0) for r in rs]))
                st["depth_median"] = _dist([r.get("depth_cm") if r.get("status") == "ok" else None for r in rs])[0]
            causes: dict[str, int] = {}
            for r in rs:
                causes[r.get("cause", "?")] = causes.get(r.get("cause", "?"), 0) + 1
            st["causes"] = ", ".join(f"{k} {v}" for k, v in sorted(causes.items(), key=lambda kv: -kv[1]))
            out.append((fname, val, st))
    return out


def breakdown_text(rows: list[dict], activity: str, markdown: bool = False) -> str:
    bd = breakdown(rows, activity)
    f = (lambda x: "fail" if np.isinf(x) else f"{x:.1f}")
    if activity == "walking":
        head = ["factor", "value", "n", "chain ok", "median MPJPE mm", "causes"]
        body = [[a, b, str(st["n"]), f"{st['chain_correct']}/{st['n']}", f(st["mpjpe_median"]), st["causes"]]
                for a, b, st in bd]
    else:
        head = ["factor", "value", "n", "coverage", "median MPJPE mm", "median depth cm", "causes"]
        body = [[a, b, str(st["n"]), f"{st['coverage_mean']:.2f}", f(st["mpjpe_median"]), f(st["depth_median"]),
                 st["causes"]] for a, b, st in bd]
    if markdown:
        return "\n".join(["| " + " | ".join(_md(h) for h in head) + " |", "|" + "---|" * len(head)] +
                         ["| " + " | ".join(_md(c) for c in b) + " |" for b in body])
    w = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    return "\n".join(["  ".join(h.ljust(w[i]) for i, h in enumerate(head))] +
                     ["  ".join(b[i].ljust(w[i]) for i in range(len(head))) for b in body])


def distribution_text(dist: dict, activity: str, markdown: bool = False) -> str:
    lines = []
    labels = {"mpjpe_mm": "MPJPE all frames mm", "mpjpe_cov_mm": "MPJPE covered mm",
              "mpjpe_rel_mm": "MPJPE rel mm", "root_dx_cm": "|ΔX| cm", "root_dy_cm": "|ΔY| cm",
              "heading_deg": "heading °", "depth_cm": "depth |Δ| cm"}
    if markdown:
        lines += ["| split | metric | median | 90th pct | worst |", "|---|---|---|---|---|"]
    for split, d in dist.items():
        extra = ""
        if activity == "walking":
            extra = (f"chain correct {d['chain_correct']}/{d['n']} ({100 * d['chain_correct'] / d['n']:.0f} %), "
                     f"mirrors warned {d['mirror_warned']}, silent mirrors {d['silent_mirrors']}, "
                     f"lost tracks {d['lost']}, false alarms {d['false_alarms']}, failed {d['failed']}")
        else:
            extra = (f"coverage mean {d['coverage_mean']:.2f} (min {d['coverage_min']:.2f}), failed {d['failed']}")
        extra += "; causes " + ", ".join(f"{k} {v}" for k, v in d.get("causes", {}).items())
        if d.get("enters"):
            extra += "; enters " + ", ".join(f"{k} {v}" for k, v in d["enters"].items())
        if not markdown:
            lines.append(f"{split} ({d['n']} scenes): {extra}")
        else:
            lines.append(f"| {split} ({d['n']}) | {_md(extra)} | | | |")
        for m, (med, p90, worst) in ((k, v) for k, v in d.items() if isinstance(v, tuple)):
            f = (lambda x: "fail" if np.isinf(x) else f"{x:.1f}")
            if markdown:
                lines.append(f"| {split} | {_md(labels[m])} | {f(med)} | {f(p90)} | {f(worst)} |")
            else:
                lines.append(f"    {labels[m]:<22} median {f(med):>7}   p90 {f(p90):>7}   worst {f(worst):>7}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--activity", choices=("walking", "golf"), default="walking")
    ap.add_argument("--quick", action="store_true", help="a handful of short scenes (smoke)")
    ap.add_argument("--scenes", type=int, default=0, help="number of scenes (default 48 walking, 24 golf)")
    ap.add_argument("--only", nargs="*", default=None, help="scene names (or prefixes such as w03) to run")
    ap.add_argument("--split", choices=("train", "test", "all"), default="all")
    ap.add_argument("--jobs", type=int, default=1, help="scenes measured at once (processes); 0: the cores "
                    "the load average leaves idle (on a shared machine keep 1 and run under nice -n 10)")
    ap.add_argument("--stage-jobs", type=int, default=1, help="independent stages and per-frame workers of one "
                    "scene's run (KEYPOSE_FLOW_JOBS, KEYPOSE_FLOW_FRAME_JOBS of the pipeline run; default 1: one "
                    "core per scene)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the design")
    ap.add_argument("--frames", type=int, default=0, help=f"frames per walking scene (default {WALK_FRAMES})")
    ap.add_argument("--cache", default=str(ROOT / "cache"), help="cache root (engine cache and stress/)")
    ap.add_argument("--mocap", default=str(DEFAULT_MOCAP), help="CMU folder with splits.yaml")
    ap.add_argument("--pipeline", default="", help="pipeline file (default pipelines/walking.yaml / golf.yaml)")
    ap.add_argument("--rerun", action="store_true", help="ignore cached scores (the engine cache still applies)")
    ap.add_argument("--rescore", action="store_true", help="score again from the stored run manifests of the "
                    "same code; never renders or runs (scenes without a stored run are left out)")
    ap.add_argument("--manifest-code", default="", help="with --rescore: the code fingerprint whose stored "
                    "runs to score (another checkout's, e.g. the baseline's; printed in its header)")
    ap.add_argument("--rerender", action="store_true", help="render the scenes again (a generator change)")
    ap.add_argument("--baseline", default="", help="a --json file of another run: per scene, then and now")
    ap.add_argument("--render-only", action="store_true", help="render the design's scenes (once) and stop")
    ap.add_argument("--list", action="store_true", help="print the design and stop")
    ap.add_argument("--json", default="", help="write rows and distributions to this JSON file")
    ap.add_argument("--markdown", default="", help="write the tables as Markdown to this file")
    args = ap.parse_args(argv)

    mocap = Path(args.mocap)
    try:
        splits = read_splits(mocap)
    except FileNotFoundError as e:
        print(e, file=sys.stderr)
        return 2
    act = args.activity
    if args.quick:
        specs = quick_design(act, splits)
    elif act == "walking":
        specs = walking_design(splits, args.scenes or 48, seed=args.seed, n_frames=args.frames or WALK_FRAMES)
    else:
        specs = golf_design(splits, args.scenes or 24, seed=args.seed)
    if args.split != "all":
        specs = [s for s in specs if s.split == args.split]
    if args.only:
        specs = [s for s in specs if any(s.name.startswith(o) for o in args.only)]
    if args.list:
        for s in specs:
            extra = (f"elev {s.elevation_deg:5.1f}° dist {s.distance:.1f} m h {s.cam_height:.2f} m" if act == "golf"
                     else f"{s.path:<8} d {s.distance:.1f} m h {s.cam_height:.2f} m")
            print(f"{s.name:<36} {s.split:<5} {s.camera:<8} {s.direction:<6} az {s.azimuth_deg:7.1f}° "
                  f"{s.person_px:6.1f}px {s.width}x{s.height} {extra} stature {s.body_scale:.2f} "
                  f"legs {s.leg_scale:.2f} arms {s.arm_scale:.2f} girth {s.girth:.2f} "
                  f"shade {s.ambient:.2f}/{s.diffuse:.2f} seed {s.seed}")
        return 0
    pipeline = Path(args.pipeline) if args.pipeline else PIPELINES[act]
    cache = Path(args.cache).resolve()
    if args.render_only:
        t0 = time.perf_counter()
        for i, s in enumerate(specs):
            t1 = time.perf_counter()
            folder = render_scene(s, cache / "stress" / "scenes", str(mocap), rerender=args.rerender)
            print(f"[{i + 1}/{len(specs)}] {folder.name} ({time.perf_counter() - t1:.1f} s)", flush=True)
        print(f"{len(specs)} scenes rendered or found in {time.perf_counter() - t0:.0f} s under {cache / 'stress' / 'scenes'}")
        return 0
    if args.manifest_code and not args.rescore:
        print("stress: --manifest-code goes with --rescore (it names stored runs of other code)", file=sys.stderr)
        return 2
    base_rows = None
    if args.baseline:
        try:
            base_rows = json.loads(Path(args.baseline).read_text())["rows"]
        except (OSError, ValueError, KeyError) as e:
            print(f"stress: --baseline {args.baseline}: not a --json file of this harness ({e})", file=sys.stderr)
            return 2
    code_fp = args.manifest_code or code_fingerprint(pipeline)
    commit = _git_commit() if not args.manifest_code else f"(stored runs of code {code_fp})"
    ncpu = os.cpu_count() or 1
    load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    jobs = auto_jobs(load1, ncpu) if args.jobs == 0 else max(1, args.jobs)
    if jobs > 1 and load1 > ncpu - jobs + 0.5:
        print(f"stress: warning: load average {load1:.1f} on {ncpu} cores: {jobs} scenes at once slow the "
              "others' work; --jobs 0 picks by load", file=sys.stderr)
    print(f"stress {act}: {len(specs)} scenes, pipeline {pipeline.relative_to(ROOT) if pipeline.is_relative_to(ROOT) else pipeline}, "
          f"commit {commit}, code {code_fp}, cache {cache}, jobs {jobs}, load {load1:.1f}", flush=True)
    t0 = time.perf_counter()
    work = [(s, cache, str(mocap), pipeline, code_fp, args.rerun, args.rescore, args.rerender, args.stage_jobs)
            for s in specs]
    rows: list[dict] = []
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            for r in ex.map(_measure_args, work):
                rows.append(r)
                _progress(r, len(rows), len(specs), act)
    else:
        for w in work:
            r = _measure_args(w)
            rows.append(r)
            _progress(r, len(rows), len(specs), act)
    wall = time.perf_counter() - t0
    skipped = [r["name"] for r in rows if r.get("status") == "not_run"]
    if skipped:
        print(f"--rescore: {len(skipped)} scene(s) without a stored run left out: {', '.join(skipped)}")
        rows = [r for r in rows if r.get("status") != "not_run"]
    dist = distributions(rows, act)
    print()
    print(table(rows, act))
    print()
    print(distribution_text(dist, act))
    print()
    print(targets_text(dist, act))
    print()
    print(breakdown_text(rows, act))
    if act == "golf":
        print()
        print(elevation_table(rows))
    if base_rows is not None:
        print(f"\nagainst the baseline {args.baseline}:")
        print(compare_text(rows, base_rows, act))
    load_end = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    print(f"\n{len(rows)} scenes in {wall:.0f} s ({sum(bool(r.get('cached')) for r in rows)} scores from the cache); "
          f"load average {load1:.1f} at the start, {load_end:.1f} at the end")
    meta = {"activity": act, "commit": commit, "code": code_fp, "pipeline": str(pipeline), "n": len(rows),
            "wall_s": wall, "utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "jobs": jobs,
            "load_start": load1, "load_end": load_end,
            "command": "python benchmarks/stress.py " + " ".join(argv if argv is not None else sys.argv[1:])}
    if args.json:
        Path(args.json).write_text(json.dumps({"meta": meta, "rows": rows, "distributions": dist}, indent=1,
                                              default=str))
    if args.markdown:
        md = [f"*{meta['utc']} UTC, commit {commit}, `{meta['command']}`, {wall:.0f} s, load average "
              f"{load1:.1f} → {load_end:.1f}, jobs {jobs}.*", "",
              table(rows, act, markdown=True), "", distribution_text(dist, act, markdown=True), "",
              targets_text(dist, act, markdown=True), "", breakdown_text(rows, act, markdown=True), ""]
        if act == "golf":
            md += [elevation_table(rows, markdown=True), ""]
        if base_rows is not None:
            md += [f"Against the baseline `{args.baseline}`:", "", compare_text(rows, base_rows, act, markdown=True), ""]
        Path(args.markdown).write_text("\n".join(md))
    return 0


def _progress(r: dict, i: int, n: int, act: str) -> None:
    if act == "walking":
        what = _cell(r, "chain", "s") + f"  MPJPE {_cell(r, 'mpjpe_mm', '.1f')} mm"
    else:
        what = f"MPJPE all {_cell(r, 'mpjpe_mm', '.1f')} mm  cov {_cell(r, 'coverage', '.2f')}"
    if r.get("enters"):
        what += f"  cause {r.get('cause', '?')}  enters {r['enters']} [{trace_cell(r)}]"
    src = "cached" if r.get("cached") else f"render {r.get('render_s', '?')} s run {r.get('run_s', '?')} s"
    print(f"[{i}/{n}] {r.get('name')}: {what}  ({src}) {r.get('error', '')[:120]}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
