"""Key-pose detection: oriented edges, per-bin truncated distance transforms, spatio-temporal
templates with learned contour weights, coarse-to-fine oriented chamfer matching, NMS.

Modules: :mod:`.edges`, :mod:`.distance`, :mod:`.contour`, :mod:`.templates`, :mod:`.weights`,
:mod:`.chamfer`, :mod:`.nms`, :mod:`.detector`, :mod:`.scoring`, :mod:`.drawing`.
"""
from .chamfer import PointSet, build_point_set, match_stack
from .detector import DetectorConfig, detect
from .templates import BankConfig, TemplateBank, build_bank

__all__ = ["PointSet", "build_point_set", "match_stack", "DetectorConfig", "detect",
           "BankConfig", "TemplateBank", "build_bank"]
