# Stochastic particles against Nelder-Mead for the refinement (same objective, same windows), on the
# circle walk of walking_eval.yaml.
#     keypose-flow sweep pipelines/experiments/refiner.yaml
name: refiner
base: ../walking_eval.yaml
variants:
  nelder_mead: {}                                   # the pipelines' default refiner
  particle: {swap: {refine: refiner/particle}}
grid:
  scene.seed: [0, 1, 2]
metrics:
  stage: evaluate
  keys: [metrics/mpjpe_mm, metrics/mpjpe_rel_mm, metrics/root_dx_cm_mean, metrics/root_dy_cm_mean,
         metrics/heading_deg_mean]
