# walking_eval.yaml with a `thin` stage between the linker and everything downstream (the paper's Fig. 21:
# every other detection ignored). thin.every = 1 is the unchanged method; the stages upstream of `thin`
# have the same cache keys as in walking_eval.yaml and are shared with it.
name: walking_eval_thinned
plugin_paths: [../stages]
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
  thin:
    uses: track/thin
    inputs: {track: link}
    params: {every: 1}
  init:
    uses: initializer/interpolate
    inputs: {track: thin, motion_model: motion_model, registration: registration}
  background:
    uses: background/homography_mosaic
    inputs: {scene: scene, registration: registration}
  appearance:
    uses: appearance/part_histograms
    inputs: {scene: scene, registration: registration, poses: init, track: thin}
  refine:
    uses: refiner/nelder_mead
    inputs: {scene: scene, registration: registration, track: thin, motion_model: motion_model,
             poses: init, background: background, appearance: appearance}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: thin, hypotheses: detect, motion_model: motion_model,
             registration: registration}
  trajectory:
    uses: export/trajectory
    inputs: {poses: refine, scene: scene, track: thin}
