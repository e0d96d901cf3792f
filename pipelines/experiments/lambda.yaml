# Table I of the paper: orientation linked to the direction of motion or not, on the circle walk of
# walking_eval.yaml, over three scene seeds. Two places link the orientation to the motion: the refiner's
# λ of Eq. 16 (squared angle between facing and moving direction) and the linker, which moves each
# retained detection's heading 60 % of the way from its template view towards the direction of travel
# (link.motion_heading_weight). `linked` is the pipelines' default; `unlinked` switches both off (the
# paper's "orientation not linked to motion"); the other two switch off one each; `lambda_200` is a
# strong λ. Everything up to the linker is computed once per seed.
#     keypose-flow sweep pipelines/experiments/lambda.yaml
name: lambda
base: ../walking_eval.yaml
variants:
  linked: {}
  unlinked: {set: {refine.lam: 0.0, link.motion_heading_weight: 0.0}}
  refiner_only: {set: {link.motion_heading_weight: 0.0}}
  linker_only: {set: {refine.lam: 0.0}}
  lambda_200: {set: {refine.lam: 200.0}}
grid:
  scene.seed: [0, 1, 2]
metrics:
  stage: evaluate
  keys: [metrics/heading_deg_mean, metrics/heading_deg_std, metrics/root_dx_cm_mean, metrics/root_dx_cm_std,
         metrics/root_dy_cm_mean, metrics/root_dy_cm_std, metrics/mpjpe_mm, metrics/mpjpe_rel_mm]
