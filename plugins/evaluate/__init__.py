"""Evaluation stages: metrics of recovered poses against the ground truth of a scene."""
