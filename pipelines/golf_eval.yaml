# Evaluation of the golf method on synthetic scenes driven by the held-out CMU swings 64_08, 64_09, 64_10
# (../shared, `test` split), static camera in front of the golfer, 320x240. Other trials and seeds:
#     keypose-flow run pipelines/golf_eval.yaml --set scene.trial=64_09 --set scene.seed=1
name: golf_eval
stages:
  scene:
    uses: source/synthetic
    params: {activity: golf, driver: trial, trial: "64_08", mocap: ../shared/mocap/cmu, width: 320,
             height: 240, seed: 0}
  motion_model:
    uses: motion_model/pca
    params: {activity: golf, components: 5, shipped: never}
  templates:
    uses: templates/spatiotemporal
    inputs: {motion_model: motion_model}
    params: {keys: [address, top, finish], views: eight}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    inputs: {hypotheses: detect, registration: registration, scene: scene}
  init:
    uses: initializer/interpolate
    inputs: {track: link, motion_model: motion_model, registration: registration}
  background:
    uses: background/static_median
    inputs: {scene: scene}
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
