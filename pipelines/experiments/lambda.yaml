# Table I of the paper: orientation linked to the direction of motion (λ of Eq. 16) or not, on the
# circle walk of walking_eval.yaml, over three scene seeds. Only refine and evaluate differ between
# the variants; everything upstream is computed once per seed.
#     keypose-flow sweep pipelines/experiments/lambda.yaml
name: lambda
base: ../walking_eval.yaml
variants:
  lambda_on: {set: {refine.lam: 200.0}}
  lambda_off: {set: {refine.lam: 0.0}}
grid:
  scene.seed: [0, 1, 2]
metrics:
  stage: evaluate
  keys: [metrics/heading_deg_mean, metrics/heading_deg_std, metrics/root_dx_cm_mean, metrics/root_dx_cm_std,
         metrics/root_dy_cm_mean, metrics/root_dy_cm_std, metrics/mpjpe_mm, metrics/mpjpe_rel_mm]
