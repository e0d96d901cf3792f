"""Scene bundles and the synthetic test world.

- :mod:`.bundle` — read/write scene bundles (video or frames folder, ``camera.yaml``,
  ``groundtruth.h5``) and build the ``scene`` artefact;
- :mod:`.synth` — the synthetic scene generator (:func:`synthesize`), with
  :mod:`.paths` (ground paths, gait looping, bending), :mod:`.camera_paths`, :mod:`.world`,
  :mod:`.textures`, :mod:`.synth_body`, :mod:`.effects`;
- :mod:`.sheet` — contact sheets with the ground-truth markers drawn.
"""
from .bundle import BundleError, read_bundle, write_bundle

__all__ = ["BundleError", "read_bundle", "write_bundle"]
