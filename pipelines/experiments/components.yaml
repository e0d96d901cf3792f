# Number of PCA components m of the motion model (1, 3, 5, 8): everything from the motion model down
# (templates, detection, linking, refinement) is recomputed per value. One seed: the costliest sweep.
#     keypose-flow sweep pipelines/experiments/components.yaml
name: components
base: ../walking_eval.yaml
grid:
  motion_model.components: [1, 3, 5, 8]
metrics:
  stage: evaluate
  keys: [metrics/mpjpe_mm, metrics/mpjpe_rel_mm, metrics/root_dx_cm_mean, metrics/root_dy_cm_mean,
         metrics/heading_deg_mean, metrics/track_recall]
