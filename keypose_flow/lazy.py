"""Heavy third-party modules imported on first use (issue 18: a fully cached rerun imports nothing heavy).

A core module writes ``from keypose_flow.lazy import cv2`` instead of ``import cv2``: the name is a
stand-in whose first attribute access (``cv2.resize``) imports the real module and keeps the attribute
in the stand-in's own ``__dict__``, so every later access is an ordinary attribute look-up (no
``__getattr__`` call, no measurable cost in an inner loop). Deciding that a stage is cached imports the
stage's module and what it imports (to read its ``Params``) but runs none of its algorithm, so neither
OpenCV (~30 ms) nor h5py (~35 ms) is loaded.

The import itself is :func:`importlib.import_module`, thread-safe (stages run in threads); unlike
:class:`importlib.util.LazyLoader` (not thread-safe before CPython 3.12) nothing about the real module
changes. A stand-in pickles as its module's name, so functions and objects that reference it travel to
worker processes (joblib, dask) unchanged.
"""
from __future__ import annotations

import importlib
from typing import Any

__all__ = ["LazyModule", "cv2", "h5py"]


class LazyModule:
    """Stand-in for the module ``name``, imported at the first attribute access.

    Parameters
    ----------
    name : str
        The module's import name (``"cv2"``).
    """

    def __init__(self, name: str):
        self.__dict__["_lazy_name"] = name

    def _lazy_module(self) -> Any:
        """The real module (imported now when it is not yet)."""
        return importlib.import_module(self.__dict__["_lazy_name"])

    def __getattr__(self, attr: str) -> Any:
        # called only for names not yet in this stand-in's __dict__
        if attr.startswith("__") and attr.endswith("__") and attr not in ("__version__", "__file__", "__path__"):
            raise AttributeError(attr)
        value = getattr(self._lazy_module(), attr)
        self.__dict__[attr] = value
        return value

    def __dir__(self) -> list[str]:
        return dir(self._lazy_module())

    def __repr__(self) -> str:
        return f"<lazy module {self.__dict__['_lazy_name']!r}>"

    def __reduce__(self) -> tuple:
        return LazyModule, (self.__dict__["_lazy_name"],)


#: OpenCV (``opencv-python-headless``)
cv2 = LazyModule("cv2")
#: h5py
h5py = LazyModule("h5py")
