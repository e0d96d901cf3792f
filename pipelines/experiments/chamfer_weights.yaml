# Learned ("Bayesian", Dimitrijevic et al. 2006) against uniform contour weights in the oriented chamfer
# distance: key-pose detection precision/recall (raw hypotheses and the linked track) and the final
# poses, on the circle walk of walking_eval.yaml.
#     keypose-flow sweep pipelines/experiments/chamfer_weights.yaml
name: chamfer_weights
base: ../walking_eval.yaml
variants:
  learned: {set: {detect.weights: template}}
  uniform: {set: {detect.weights: uniform}}
metrics:
  stage: evaluate
  keys: [metrics/hyp_recall, metrics/hyp_precision, metrics/track_recall, metrics/track_precision,
         metrics/mpjpe_mm, metrics/heading_deg_mean]
