"""Where the export stages write: the output folder (``export/folder`` or ``out_dir``), the one atomic
file write, and the artefact of an exported file."""
from __future__ import annotations

import os
import re
from pathlib import Path

from keypose_flow.export.images import bytes_to_array


def scene_slug(scene: dict | None) -> str:
    """The scene's name as a folder name: characters other than letters, digits, ``.``, ``_`` and ``-``
    become ``_``; ``"scene"`` when the scene has no name."""
    name = str((scene or {}).get("name", "") or "")
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return slug or "scene"


def out_folder(out_dir: str, inputs: dict) -> str:
    """Where an export writes: its own ``out_dir`` when set (``{scene}`` there is replaced by the scene's
    name), else the path of the ``folder`` input (``export/folder``: one parameter moves every export of
    a pipeline), else ``''`` (keep the file only in the artefact)."""
    if out_dir:
        return out_dir.replace("{scene}", scene_slug(inputs.get("scene")))
    folder = inputs.get("folder")
    if isinstance(folder, dict) and folder.get("path"):
        return str(folder["path"])
    return ""


def write_file(out_dir: str, filename: str, data: bytes, log) -> str:
    """Write ``data`` to ``out_dir/filename`` atomically (temp + rename); return the path ('' if no out_dir)."""
    if not out_dir:
        return ""
    d = Path(out_dir).expanduser()
    d.mkdir(parents=True, exist_ok=True)
    path = d / filename
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    log.info("wrote %s (%d bytes)", path, len(data))
    return str(path)


def file_artefact(data: bytes, path: str, mime: str, **extra) -> dict:
    """The artefact of an exported file: its bytes as uint8, where it was written, and its type."""
    return {"bytes": bytes_to_array(data), "path": path, "mime": mime, "n_bytes": len(data), **extra}
