"""Path resolution shared by the source stages: a relative path is taken relative to the current
directory when it exists there, else relative to the repository root (where ``../shared`` lives)."""
from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def resolve(path: str) -> Path:
    """Absolute path for a stage parameter (see the module docstring)."""
    p = Path(path).expanduser()
    if p.is_absolute() or p.exists():
        return p.resolve()
    return (REPO_ROOT / p).resolve()
