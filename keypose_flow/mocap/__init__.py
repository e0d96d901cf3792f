"""Motion capture: ASF/AMC/BVH I/O, rotations, kinematics, HumanEva markers, headings, key postures.

Conventions (see :mod:`keypose_flow.mocap.skeleton`): world metres, z up; CMU files are converted from
y-up at load; ``rotations (T, B, 3)`` are local rotation vectors and ``joints[:, b]`` is the end of
bone b.
"""
from .amc import Trial, load_trial, read_amc
from .asf import MocapFormatError, read_asf
from .floor import level_trial
from .kinematics import forward_kinematics
from .markers import MARKER_NAMES, heading_from_joints, markers_from_joints
from .skeleton import CMU_BONES, Skeleton
from .standard import STANDARD_HEIGHT, standard_skeleton

__all__ = ["Trial", "load_trial", "read_amc", "MocapFormatError", "read_asf", "level_trial",
           "forward_kinematics", "MARKER_NAMES", "heading_from_joints", "markers_from_joints",
           "CMU_BONES", "Skeleton", "STANDARD_HEIGHT", "standard_skeleton"]
from .bvh import parse_bvh, poses_to_bvh, read_bvh, write_bvh  # noqa: E402

__all__ += ["read_bvh", "write_bvh", "parse_bvh", "poses_to_bvh"]
