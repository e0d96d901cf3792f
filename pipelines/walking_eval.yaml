# Evaluation of the walking method on a synthetic scene driven by a held-out CMU trial (../shared, `test`
# split): 07_03 walking a circle of radius 5 m (the paper's Table I scene), 250 frames at 25 fps, 320x240,
# a camera that follows and pans, clutter, distractors, noise. The other eval scene and the seeds are
# overrides, e.g.
#     keypose-flow run pipelines/walking_eval.yaml --set scene.trial=05_01 --set scene.path=straight
#     keypose-flow run pipelines/walking_eval.yaml --set scene.seed=1
# Metrics: the `evaluate` stage (group `metrics`). tools/make_results.py runs all of them.
name: walking_eval
stages:
  scene:
    uses: source/synthetic
    params: {activity: walking, driver: trial, trial: "07_03", mocap_dir: ../shared/mocap/cmu, n_frames: 250,
             width: 320, height: 240, path: circle, radius: 5.0, seed: 0}
  motion_model:
    uses: motion_model/pca
    params: {activity: walking, components: 5, shipped: never}
  templates:
    uses: templates/spatiotemporal
    inputs: {motion_model: motion_model}
    params: {keys: [left_front], views: six}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates}
  registration:
    uses: registration/homography_chain
    inputs: {scene: scene, hypotheses: detect}
  link:
    uses: linker/viterbi
    inputs: {hypotheses: detect, registration: registration, scene: scene}
  init:
    uses: initializer/interpolate
    inputs: {track: link, motion_model: motion_model, registration: registration}
  background:
    uses: background/homography_mosaic
    inputs: {scene: scene, registration: registration}
  appearance:
    uses: appearance/part_histograms
    inputs: {scene: scene, registration: registration, poses: init, track: link}
  refine:
    uses: refiner/nelder_mead
    inputs: {scene: scene, registration: registration, track: link, motion_model: motion_model,
             poses: init, background: background, appearance: appearance}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: link, hypotheses: detect, motion_model: motion_model,
             registration: registration}
  trajectory:
    uses: export/trajectory
    inputs: {poses: refine, scene: scene, track: link}
