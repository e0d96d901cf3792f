# Evaluation of the golf method on synthetic scenes driven by the held-out CMU swings 64_08, 64_09, 64_10
# (../shared, `test` split), static camera in front of the golfer, 320x240. Other trials and seeds:
#     keypose-flow run pipelines/golf_eval.yaml --set scene.trial=64_09 --set scene.seed=1
name: golf_eval
stages:
  scene:
    uses: source/synthetic
    params: {activity: golf, driver: trial, trial: "64_08", mocap_dir: ../shared/mocap/cmu, width: 320,
             height: 240, seed: 0}
  motion_model:
    uses: motion_model/pca
    params: {activity: golf, components: 5, shipped: never}
  templates:
    uses: templates/spatiotemporal
    inputs: {motion_model: motion_model}
    # the scenes' camera stands 2 m high, 5 m in front: the feet are seen from ~22° above, so the virtual
    # cameras look down 15-28° (the default 0-15° puts the anchor ~2 px = 10 cm of depth too low); scales
    # 5 % apart (10 % apart leaves the anchor up to 10 px off when the golfer falls between two scales)
    params: {keys: [address, top, finish], views: eight, elevation_min_deg: 15, elevation_max_deg: 28,
             base_height: 70, scale_step: 1.05, n_scales: 11}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    inputs: {hypotheses: detect, registration: registration, scene: scene, motion_model: motion_model}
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
    # foot term on (keypose_flow/feet.py): the points the golf model's own swing keeps planted do not
    # drift; the trailing heel may lift at the finish. Eval 64_08-10 x 3 seeds, off -> on: MPJPE 83.0 ->
    # 86.2 mm (+3.8 %), sliding 7.61 -> 7.27 cm/s, drift 3.28 -> 3.18 cm (docs/world.md); false: ablation
    params: {foot_contact: true}
    inputs: {scene: scene, registration: registration, track: link, motion_model: motion_model,
             poses: init, background: background, appearance: appearance}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: link, hypotheses: detect, motion_model: motion_model,
             registration: registration}
  trajectory:
    uses: export/trajectory
    inputs: {poses: refine, scene: scene, track: link}
