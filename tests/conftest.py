"""Shared fixtures. Tests that need ../shared (real CMU mocap, the real golf clip) use the
``shared_dir`` / ``cmu_dir`` / ``golf_video`` fixtures, which skip with a reason where it is absent."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: ``$KEYPOSE_FLOW_SHARED`` when set and not empty (an empty value used to mean the current folder), else ../shared
SHARED = Path(os.environ.get("KEYPOSE_FLOW_SHARED") or ROOT.parent / "shared")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not (SHARED / "mocap" / "cmu" / "splits.yaml").is_file():
        pytest.skip(f"needs the shared data folder {SHARED} (CMU mocap, golf clip); not present here")
    return SHARED


@pytest.fixture(scope="session")
def cmu_dir(shared_dir: Path) -> Path:
    return shared_dir / "mocap" / "cmu"


@pytest.fixture(scope="session")
def golf_video(shared_dir: Path) -> Path:
    p = shared_dir / "videos" / "golfdb_swing.mp4"
    if not p.is_file():
        pytest.skip(f"needs {p} (the real golf clip); not present here")
    return p
