"""The candidate chains' names grouped by the detections they stand on: a leaf module (no imports), so
that a stage which only needs the names (``placement/ground_contact``) does not take the whole refiner
into its code fingerprint (importing :mod:`keypose_flow.refine.chains` for this constant made every edit
of the refiner's code re-run the placement and everything after it).
"""

#: the members of a group of the same detections (one chain's phases), the chain the linker gave first
#: (its prior): ``{first chain: (every chain on its detections)}``
SAME_DETECTIONS = {"kept": ("kept", "mirror", "quarter", "three_quarter"),
                   "shifted": ("shifted", "shifted_mirror", "shifted_quarter", "shifted_three_quarter")}

__all__ = ["SAME_DETECTIONS"]
