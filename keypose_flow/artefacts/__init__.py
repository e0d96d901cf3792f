"""Typed views of the artefacts that flow between stages (docs/ARCHITECTURE.md, "Artefact contracts").

- :class:`Scene`: frames, fps, K, ``H_ground_ref`` … and the optional :class:`GroundTruth` group
  (``source/*``);
- :class:`Hypotheses`: key-posture detections, length N (``detector/*``);
- :class:`Registration`: per-frame ground homographies (``registration/*``);
- :class:`Track`: retained detections and the trajectory through them (``linker/*``);
- :class:`Poses`: one pose per frame (``initializer/*``, ``refiner/*``).

``View.from_artefact(d, where=...)`` checks a plain artefact dict — every required field present, dtypes
(integer arrays become int64, real arrays float64, without a copy when they already are), shapes with
symbolic dimensions that agree across fields (``T`` of ``H_ground`` = ``T`` of ``valid``), plus a few
checks across fields — and raises :class:`ArtefactError` naming the artefact, the field, what was expected
and found, and which stages produce it. Keys the view does not declare are kept in ``view.extras``;
``view.to_artefact()`` gives the dict back. ``MotionModel`` (keypose_flow.motion_model) and
``TemplateBank`` (keypose_flow.detect.templates) follow the same protocol.

This package is core: it imports neither the engine nor any plugin.

How to adopt in a plugin
------------------------
1. Declare the ports with their views (``Port`` is a ``str``: the doc keeps working everywhere)::

       from keypose_flow.artefacts import Registration, Scene, Track
       from keypose_flow.engine.stage import Port, Stage

       class MyStage(Stage):
           inputs = {"scene": Port(Scene, "frames, K"), "track": Port(Track, "retained detections")}
           outputs = {"registration": Port(Registration, "H_ground (T, 3, 3) ...")}

   ``resolve`` (keypose_flow.engine.spec) now rejects, before anything runs and with file:line, a
   pipeline that connects e.g. a ``Registration`` output to this ``track`` input. An undeclared side
   (a plain-string port, a third-party stage) is accepted as before.
2. In ``run``, read typed inputs instead of indexing dicts and casting::

       scene = self.input_view(inputs, "scene")     # Scene, validated (None: optional and unconnected)
       T, K = scene.n_frames, scene.K               # int64 / float64 arrays, no np.asarray(..., int)

   (or ``Scene.from_artefact(inputs["scene"], where="kind/name: input 'scene'")``).
3. Return ``{"registration": Registration(H_ground=..., ...).to_artefact()}`` — or keep building the
   dict in the core function, as long as it matches the view (a test can round-trip it:
   ``View.from_artefact(out).to_artefact()``).
4. Tests that feed a stage hand-made partial artefacts must now give the whole contract (e.g.
   ``Registration.static_camera(T, H).to_artefact()``), or the stage says which field is missing.

A view of an artefact with extra, plugin-specific keys needs no new class: they ride in ``extras``. Add
a field to a view (optional, with ``optional=True``) when a consumer reads it.
"""
from .hypotheses import Hypotheses
from .poses import Poses
from .registration import Registration
from .scene import GroundTruth, Scene
from .schema import ArtefactError, ArtefactView, FieldSpec, array, nested, scalar
from .track import Track

__all__ = ["Scene", "GroundTruth", "Hypotheses", "Registration", "Track", "Poses", "ArtefactError",
           "ArtefactView", "FieldSpec", "array", "scalar", "nested"]
