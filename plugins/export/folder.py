"""``export/folder``: the one folder every export of a pipeline writes to.

Each export stage (``export/overlay``, ``contact_sheet``, ``trajectory``, ``sideview``, ``table``,
``poses_2d``, ``bvh``) takes this stage's output on its optional ``folder`` input and writes there unless
its own ``out_dir`` is set. So ``--set out.path=DIR`` moves all of a pipeline's files at once. The
default, ``out/{scene}``, is ``out/<scene name>/`` relative to the folder the command runs in.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.engine.stage import Stage, param

from .files import scene_slug


@dataclass
class Params:
    path: str = param("out/{scene}", "output folder of every export connected to this stage; '{scene}' is "
                                     "replaced by the scene's name (relative: to the current folder)")


class OutputFolder(Stage):
    """Resolve the output folder of a run from the scene's name."""

    kind, name, version = "export", "folder", "1"
    Params = Params
    inputs = {"scene": "scene (its `name`)"}
    outputs = {"folder": "`path` str: the folder the connected exports write to"}

    def run(self, inputs, params, ctx):
        if not params.path:
            raise ValueError("export/folder: 'path' is empty; give a folder, e.g. --set out.path=results/")
        return {"folder": {"path": params.path.replace("{scene}", scene_slug(inputs["scene"]))}}
