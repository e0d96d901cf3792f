# Fig. 3 of the paper: the likelihood with a synthesised background (homography mosaic) or without a
# background model (background/none), on the circle walk of walking_eval.yaml.
#     keypose-flow sweep pipelines/experiments/background.yaml
name: background
base: ../walking_eval.yaml
variants:
  mosaic: {}
  none: {swap: {background: background/none}}
grid:
  scene.seed: [0, 1, 2]
metrics:
  stage: evaluate
  keys: [metrics/mpjpe_mm, metrics/mpjpe_rel_mm, metrics/root_dx_cm_mean, metrics/root_dy_cm_mean,
         metrics/heading_deg_mean]
