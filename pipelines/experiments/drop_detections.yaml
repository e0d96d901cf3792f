# Fig. 21 of the paper: ignore every other retained detection (thin.every = 2, two offsets) against all of
# them, on the circle walk. Costs only the stages downstream of the linker. Note: the key-pose precision
# and recall of the evaluate stage are those of the thinned track.
#     keypose-flow sweep pipelines/experiments/drop_detections.yaml
name: drop_detections
base: walking_eval_thinned.yaml
variants:
  all: {set: {thin.every: 1}}
  every_other: {set: {thin.every: 2, thin.offset: 0}}
  every_other_odd: {set: {thin.every: 2, thin.offset: 1}}
grid:
  scene.seed: [0, 1, 2]
metrics:
  stage: evaluate
  keys: [metrics/mpjpe_mm, metrics/mpjpe_rel_mm, metrics/root_dx_cm_mean, metrics/root_dy_cm_mean,
         metrics/heading_deg_mean, metrics/coverage]
