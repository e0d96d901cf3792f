"""Path resolution shared by the source stages: a relative path is taken relative to the current
directory when it exists there, else relative to the repository root (where ``../shared`` lives);
:func:`keypose_flow.scenes.synth.repository_path` (``SynthConfig.mocap_dir`` resolves the same way)."""
from __future__ import annotations

from pathlib import Path

from keypose_flow.scenes.synth import repository_path

REPO_ROOT = Path(__file__).resolve().parents[1]


def resolve(path: str) -> Path:
    """Absolute path for a stage parameter (see the module docstring)."""
    return repository_path(path)
