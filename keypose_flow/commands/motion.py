"""``keypose-flow train-motion``, ``keypose-flow plot-motion`` and ``keypose-flow mocap-figures``.

Also runnable without the engine's CLI::

    python -m keypose_flow.commands.motion train --activity all            # rebuild the shipped models
    python -m keypose_flow.commands.motion plot walking --out sheet.png     # MODEL: activity or .h5 path
    python -m keypose_flow.commands.motion figures --out docs/figures       # mocap_*.png of docs/mocap.md
"""
from __future__ import annotations

import argparse
import hashlib
import logging
import sys
from pathlib import Path

from ..cli import _count  # the CLI's one integer-with-a-minimum argparse type

__all__ = ["register", "main"]

log = logging.getLogger(__name__)
_REPO = Path(__file__).resolve().parents[2]
DEFAULT_MOCAP = "../shared/mocap/cmu"


def _mocap_dir(text: str) -> Path:
    p = Path(text).expanduser()
    return p if p.is_absolute() or p.exists() else (_REPO / p).resolve()


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_splits(mocap: Path, activities: tuple[str, ...], split: str) -> None:
    """Validate ``<mocap>/splits.yaml`` for the activities and split asked for, before anything is
    trained or written: a mapping ``ACTIVITY: {skeletons: {SUBJECT: file.asf}, SPLIT: [trial.amc or
    {trial: file.amc, subject: S}, ...]}`` whose files exist.

    Raises
    ------
    keypose_flow.textio.InputError
        Naming ``splits.yaml`` (and the key) and the fix.
    """
    from ..textio import InputError, load_yaml_file
    spec = mocap / "splits.yaml"
    if not mocap.is_dir():
        raise InputError(f"--mocap {mocap}: not a folder; point it to the CMU data (ASF/AMC files and "
                         "splits.yaml), e.g. ../shared/mocap/cmu")
    cfg = load_yaml_file(spec, "splits file", max_bytes=1 << 20)
    if not isinstance(cfg, dict):
        raise InputError(f"{spec}: expected a mapping ACTIVITY: {{skeletons: ..., {split}: [...]}}, got "
                         f"{type(cfg).__name__}")
    for act in activities:
        a = cfg.get(act)
        if not isinstance(a, dict):
            raise InputError(f"{spec}: no mapping for activity {act!r}; add '{act}: {{skeletons: {{SUBJECT: "
                             f"file.asf}}, {split}: [trial.amc, ...]}}'")
        sk = a.get("skeletons")
        if not isinstance(sk, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in sk.items()):
            raise InputError(f"{spec}: {act}.skeletons must map subject (a quoted string, e.g. \"07\") -> "
                             ".asf file")
        items = a.get(split)
        if not isinstance(items, list) or not items:
            raise InputError(f"{spec}: {act}.{split} must be a non-empty list of trials (e.g. 07_01.amc)")
        for i, item in enumerate(items):
            rel = item.get("trial") if isinstance(item, dict) else item
            if not isinstance(rel, str) or not rel:
                raise InputError(f"{spec}: {act}.{split}[{i}] must be a trial file name or {{trial: FILE}}")
            subject = str(item.get("subject", Path(rel).stem.split("_")[0])) if isinstance(item, dict) \
                else Path(rel).stem.split("_")[0]
            if subject not in sk:
                raise InputError(f"{spec}: {act}.{split}[{i}] ({rel}) names subject {subject!r} without a "
                                 f"skeleton in {act}.skeletons")
            for f in (mocap / rel, mocap / sk[subject]):
                if not f.is_file():
                    raise InputError(f"{spec}: {act}.{split}[{i}]: {f} is missing or not a file")


def cmd_train(args: argparse.Namespace) -> int:
    from .. import motion_model as mm
    from ..mocap.dataset import split_files

    mocap = _mocap_dir(args.mocap)
    out_dir = Path(args.out) if args.out else mm.SHIPPED_DIR
    acts = ("walking", "golf") if args.activity == "all" else (args.activity,)
    check_splits(mocap, acts, args.split)  # everything is checked before anything is written
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out {out_dir}: not a folder")
    out_dir.mkdir(parents=True, exist_ok=True)
    models = []
    for act in acts:
        models.append(mm.train_motion_model(mocap, act, args.split, args.components, args.samples))
    for act, model in zip(acts, models):
        files = split_files(mocap, act, args.split)
        prov = {"command": "keypose-flow train-motion", "activity": act, "split": args.split,
                "components": args.components, "samples_per_cycle": args.samples,
                "trials": {f.name: _digest(f.amc) for f in files},
                "skeletons": {f.asf.name: _digest(f.asf) for f in files}}
        path = out_dir / f"{act}.h5"
        mm.save_model(model, path, prov)
        ve = model.variance_explained
        sys.stdout.write(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB): {act}, "
                         f"{len(model.train_names)} samples from {len(files)} trials, m={model.n_components}, "
                         f"variance explained {ve[-1]:.3f} ({' '.join(f'{v:.3f}' for v in ve)})\n")
    return 0


def _load(model: str):
    from .. import motion_model as mm
    if model in ("walking", "golf"):
        return mm.load_shipped(model)
    return mm.load_model(model)


def cmd_plot(args: argparse.Namespace) -> int:
    import cv2

    from ..mocap.figures import motion_sheet

    model = _load(args.model)
    if args.components:
        model = model.truncated(min(args.components, model.n_components))
    img = motion_sheet(model, n_phases=args.phases, sigmas=args.sigmas)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), img):
        sys.stderr.write(f"plot-motion: could not write {args.out}\n")
        return 1
    sys.stdout.write(f"wrote {args.out} ({img.shape[1]}x{img.shape[0]})\n")
    return 0


def cmd_figures(args: argparse.Namespace) -> int:
    """Regenerate the pictures of docs/mocap.md."""
    import cv2
    import numpy as np

    from ..body import standard_body
    from ..mocap.dataset import load_split
    from ..mocap.figures import contact_sheet, keypose_sheet, motion_sheet, render_pose_tile
    from ..mocap.kinematics import forward_kinematics
    from ..mocap.rotations import matrix_to_rotvec, rot_z
    from ..mocap.standard import standard_skeleton

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    mocap = _mocap_dir(args.mocap)
    written = []
    for act in ("walking", "golf"):
        trials = load_split(mocap, act, "train")
        img = keypose_sheet(trials, act)
        p = out / f"mocap_keyposes_{act}.png"
        cv2.imwrite(str(p), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        written.append(p)
        p = out / f"mocap_model_{act}.png"
        cv2.imwrite(str(p), motion_sheet(_load(act), n_phases=8, tile=(64, 90)),
                    [cv2.IMWRITE_PNG_COMPRESSION, 9])
        written.append(p)
    # the standard body: rest pose front/side, and a walking and a golf pose of the shipped models
    body = standard_body(hands=True)
    sk = standard_skeleton()
    rot = np.zeros((1, sk.n_bones, 3))
    rot[0, 0] = matrix_to_rotvec(rot_z(np.pi / 2))  # rest pose turned to face +x
    J, _ = forward_kinematics(sk, np.array([[0.0, 0.0, 0.98]]), rot)
    tiles = [render_pose_tile(J[0], 0.0, body, (150, 190), 2.0, "rest, front"),
             render_pose_tile(J[0], np.pi / 2, body, (150, 190), 2.0, "rest, side")]
    for act, mu, az in (("walking", 0.0, np.pi / 2), ("walking", 0.0, np.pi / 4), ("golf", 0.45, 0.0)):
        m = _load(act)
        mu_ = m.key_phases[1] if act == "golf" else mu
        Jm = m.joints(np.array([mu_]), np.zeros(m.n_components), np.zeros((1, 2)), np.zeros(1))
        tiles.append(render_pose_tile(Jm[0], az, body, (150, 190), 2.0, f"{act} mu={mu_:.2f}"))
    p = out / "mocap_body.png"
    cv2.imwrite(str(p), contact_sheet(tiles, len(tiles), "standard body on the standard skeleton "
                                      f"({sk.height():.2f} m); label colours per part"),
                [cv2.IMWRITE_PNG_COMPRESSION, 9])
    written.append(p)
    for p in written:
        sys.stdout.write(f"wrote {p} ({p.stat().st_size / 1024:.0f} KiB)\n")
    return 0


def _guard(fn):
    """Report a user error (missing file, bad argument) as one line on stderr, exit code 2."""
    def run(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except (OSError, ValueError, KeyError) as e:  # incl. InputError, MocapFormatError, unreadable files
            msg = " ".join(str(e).split())
            sys.stderr.write(f"{fn.__name__.replace('cmd_', '')}: {msg[:600]}\n")
            return 2
    run.__name__ = fn.__name__
    return run


def _add_train(sub, name: str) -> None:
    p = sub.add_parser(name, help="train the PCA motion models from CMU mocap (rebuilds the shipped ones)")
    p.add_argument("--activity", default="all", choices=("walking", "golf", "all"))
    p.add_argument("--mocap", default=DEFAULT_MOCAP, help="CMU folder with splits.yaml")
    p.add_argument("--split", default="train")
    p.add_argument("--components", type=_count(1, "--components"), default=5)
    p.add_argument("--samples", type=_count(2, "--samples"), default=100, help="poses per cycle / swing")
    p.add_argument("--out", default="", help="output folder (default: keypose_flow/data/models)")
    p.set_defaults(func=_guard(cmd_train))


def _add_plot(sub, name: str) -> None:
    p = sub.add_parser(name, help="draw a motion model: poses along the phase and ±2σ per component")
    p.add_argument("model", help="'walking', 'golf' (the shipped models) or a model .h5 file")
    p.add_argument("--out", required=True, help="PNG to write")
    p.add_argument("--phases", type=_count(1, "--phases"), default=8)
    p.add_argument("--sigmas", type=float, default=2.0)
    p.add_argument("--components", type=int, default=0, help="show only the first m (0: all)")
    p.set_defaults(func=_guard(cmd_plot))


def _add_figures(sub, name: str) -> None:
    p = sub.add_parser(name, help="regenerate docs/figures/mocap_*.png")
    p.add_argument("--mocap", default=DEFAULT_MOCAP)
    p.add_argument("--out", default=str(_REPO / "docs" / "figures"))
    p.set_defaults(func=_guard(cmd_figures))


def register(subparsers) -> None:
    """Add ``train-motion``, ``plot-motion`` and ``mocap-figures`` to the ``keypose-flow`` parser."""
    _add_train(subparsers, "train-motion")
    _add_plot(subparsers, "plot-motion")
    _add_figures(subparsers, "mocap-figures")


def main(argv: list[str] | None = None) -> int:
    """``python -m keypose_flow.commands.motion {train,plot,figures} ...``."""
    parser = argparse.ArgumentParser(prog="python -m keypose_flow.commands.motion")
    sub = parser.add_subparsers(dest="cmd", required=True)
    _add_train(sub, "train")
    _add_plot(sub, "plot")
    _add_figures(sub, "figures")
    register(sub)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
