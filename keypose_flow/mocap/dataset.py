"""The CMU trials named by ``splits.yaml`` (which trials train the motion models, which are held out)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from .amc import Trial, load_trial
from .floor import level_trial

__all__ = ["TrialFile", "split_files", "load_split", "ACTIVITIES"]

ACTIVITIES = ("walking", "golf")


@dataclass(frozen=True)
class TrialFile:
    """One trial of a split: its motion, its skeleton and its name (e.g. ``"07_01"``)."""

    name: str
    amc: Path
    asf: Path


def split_files(cmu_dir: str | Path, activity: str, split: str = "train") -> list[TrialFile]:
    """The trial files of ``activity``'s ``split`` listed in ``<cmu_dir>/splits.yaml``.

    Raises
    ------
    FileNotFoundError
        If the folder or ``splits.yaml`` is missing (the message says what to point to).
    ValueError
        For an unknown activity or split.
    """
    cmu_dir = Path(cmu_dir)
    spec = cmu_dir / "splits.yaml"
    if not spec.is_file():
        raise FileNotFoundError(f"{spec} not found: point the mocap folder to the CMU data "
                                "(ASF/AMC files and splits.yaml), e.g. ../shared/mocap/cmu")
    cfg = yaml.safe_load(spec.read_text())
    if activity not in cfg:
        raise ValueError(f"{spec}: no activity {activity!r}; known: "
                         f"{', '.join(k for k in cfg if isinstance(cfg[k], dict))}")
    act = cfg[activity]
    if split not in act:
        raise ValueError(f"{spec}: activity {activity!r} has no split {split!r}; known: "
                         f"{', '.join(k for k in act if k != 'skeletons')}")
    out = []
    for item in act[split]:
        rel = item["trial"] if isinstance(item, dict) else item
        name = Path(rel).stem
        subject = str(item.get("subject", name.split("_")[0])) if isinstance(item, dict) else name.split("_")[0]
        if subject not in act["skeletons"]:
            raise ValueError(f"{spec}: trial {rel} names subject {subject!r} without a skeleton")
        out.append(TrialFile(name, cmu_dir / rel, cmu_dir / act["skeletons"][subject]))
    return out


def load_split(cmu_dir: str | Path, activity: str, split: str = "train", level: bool = True
               ) -> list[Trial]:
    """Load the trials of a split, levelled on their stance feet (see :func:`level_trial`)."""
    trials = []
    for tf in split_files(cmu_dir, activity, split):
        tr = load_trial(tf.amc, tf.asf)
        trials.append(level_trial(tr)[0] if level else tr)
    return trials
