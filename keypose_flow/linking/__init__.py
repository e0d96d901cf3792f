"""Linking sparse key-posture detections into a track: Viterbi (walking), golf pairing, greedy baseline."""
from keypose_flow.linking.common import (Track, check_hypotheses, ground_positions, interpolate_trajectory,
                                         world_headings, wrap_angle)
from keypose_flow.linking.golf import GolfParams, golf_trajectory, link_golf
from keypose_flow.linking.greedy import GreedyParams, link_greedy
from keypose_flow.linking.viterbi import ViterbiParams, link_viterbi, rival_chain

__all__ = ["Track", "check_hypotheses", "ground_positions", "interpolate_trajectory", "world_headings",
           "wrap_angle", "GolfParams", "golf_trajectory", "link_golf", "GreedyParams", "link_greedy",
           "ViterbiParams", "link_viterbi", "rival_chain"]
