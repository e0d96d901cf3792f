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
    # the scene's camera decides the bank (keypose_flow/detect/bank_camera.py): the virtual cameras stand
    # where the real one does (elevation to the golfer's mid-height, distance) and the scales span the
    # golfer's expected height; scales 5 % apart (10 % left the anchor up to 10 px off between two scales)
    inputs: {motion_model: motion_model, scene: scene}
    params: {keys: [address, top, finish], views: eight, scale_step: 1.05}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    # templates: each linked key's view between the bank's 45° views from the neighbouring views' chamfer
    # costs (keypose_flow/detect/golf_view.py), then one frame heading per swing (one_stance)
    inputs: {hypotheses: detect, registration: registration, scene: scene, motion_model: motion_model,
             templates: templates}
  init:
    uses: initializer/interpolate
    inputs: {track: link, motion_model: motion_model, registration: registration}
  size:
    uses: placement/golf_size
    # the golfer's size from the linked keys' template heights at the camera's depth
    # (keypose_flow/placement/golf.py; docs/detect.md)
    inputs: {scene: scene, registration: registration, track: link, hypotheses: detect, poses: init,
             motion_model: motion_model}
  background:
    uses: background/static_median
    inputs: {scene: scene}
  appearance:
    uses: appearance/part_histograms
    inputs: {scene: scene, registration: registration, poses: size, track: link}
  refine:
    uses: refiner/nelder_mead
    # foot term on (keypose_flow/feet.py): the points the golf model's own swing keeps planted do not
    # drift; the trailing heel may lift at the finish. Eval 64_08-10 x 3 seeds, off -> on: MPJPE 83.0 ->
    # 86.2 mm (+3.8 %), sliding 7.61 -> 7.27 cm/s, drift 3.28 -> 3.18 cm (docs/world.md); false: ablation
    params: {foot_contact: true}
    inputs: {scene: scene, registration: registration, track: link, motion_model: motion_model,
             poses: size, background: background, appearance: appearance}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: link, hypotheses: detect, motion_model: motion_model,
             registration: registration}
  trajectory:
    uses: export/trajectory
    inputs: {poses: refine, scene: scene, track: link}
