"""Exports of recovered motion: overlay videos, side views, contact sheets, trajectory plots, tables, BVH.

Every function here returns images or encoded bytes (PNG, MP4, CSV, JSON) and writes a file only when it
is given a path; the export *stages* keep the bytes in their artefact so the cache stays the source of
truth (see ``plugins/export/``).
"""
from .skeleton import marker_bones, project_points, camera_from_ground_homography, draw_skeleton
from .images import encode_png, decode_png, encode_mp4, decode_mp4

__all__ = ["marker_bones", "project_points", "camera_from_ground_homography", "draw_skeleton",
           "encode_png", "decode_png", "encode_mp4", "decode_mp4"]
