"""A first-party helper the toy ``scale`` stage imports (its code enters that stage's fingerprint)."""
import numpy as np


def scale(values, gain):
    """Multiply by ``gain``."""
    return np.asarray(values, dtype=float) * gain
