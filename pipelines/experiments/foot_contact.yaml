# Feet on the ground (issue 9): the refiners' foot-contact term (keypose_flow/feet.py; walking: stance
# feet, labelled on the initialisation, stay at their clearance above z = 0 and do not slide) against
# its ablation (refine.foot_contact: false), on both walking eval scenes of walking_eval.yaml: the
# circle walk of 07_03 and the straight walk of 05_01 (moving camera). Only refine and evaluate differ
# between on and off; everything upstream is computed once per scene.
#     keypose-flow sweep pipelines/experiments/foot_contact.yaml
# Golf (the points the model's own swing keeps planted do not drift; on in the golf pipelines), ablation
# per held-out swing 64_08, 64_09, 64_10 and scene seed 0-2:
#     keypose-flow run pipelines/golf_eval.yaml --set scene.trial=64_09 --set scene.seed=1 --set refine.foot_contact=false
# and the earlier golf term (every foot point planted throughout): --set refine.foot_labels=all
# Foot sliding and height: keypose_flow.feet.evaluate_feet on the refine output (docs/world.md).
name: foot_contact
base: ../walking_eval.yaml
variants:
  circle_on: {}
  circle_off: {set: {refine.foot_contact: false}}
  straight_on: {set: {scene.trial: "05_01", scene.path: straight}}
  straight_off: {set: {scene.trial: "05_01", scene.path: straight, refine.foot_contact: false}}
metrics:
  stage: evaluate
  keys: [metrics/mpjpe_mm, metrics/mpjpe_rel_mm, metrics/root_dx_cm_mean, metrics/root_dy_cm_mean,
         metrics/heading_deg_mean]
