# The full method on golf, out of the box: an embedded synthetic swing driven by the shipped golf model
# (no ../shared needed), static camera in front of the golfer. Run from the repository root:
#     keypose-flow run pipelines/golf.yaml
# Files go to out/golf/. Golf links the detected address/top/finish key poses of a swing
# (linker/golf_pair) and refines (α, rotation about z) with the root fixed.
name: golf
stages:
  scene:
    uses: source/synthetic
    params: {activity: golf, driver: model, width: 320, height: 240, seed: 0}
  motion_model:
    uses: motion_model/pca
    params: {activity: golf, components: 5, shipped: always}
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
    # each kept hypothesis's scale and ground anchor refined continuously on the frame's distance images
    # (keypose_flow/detect/anchor.py): a template a step smaller or larger than the golfer leaves its feet
    # 1-3 px off his, 5-25 cm of depth at 72 px; the golfer's size (placement/golf_size) reads the refined
    # height. Stress train swings g12-g23 (docs/notes/2026-12-18d-golf.md): off -> on
    params: {anchor_refine: "on"}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    # templates: each linked key's view between the bank's 45° views from the neighbouring views' chamfer
    # costs (keypose_flow/detect/golf_view.py), then one frame heading per swing (one_stance); address_feet
    # (the address anchor's row from its template's feet) stays off: not a gain on the train swings
    inputs: {hypotheses: detect, registration: registration, scene: scene, motion_model: motion_model,
             templates: templates}
  init:
    uses: initializer/interpolate
    inputs: {track: link, motion_model: motion_model, registration: registration}
  size:
    uses: placement/golf_size
    # the golfer's size from the linked keys' template heights at the camera's depth
    # (keypose_flow/placement/golf.py; docs/detect.md); stature_sigma: the heights, under a stature prior
    # (σ 4.6 %), a second measurement of the distance beside the feet's row, combined by their σ (the row's
    # σ 0.25 px / tan(elevation): counts at 5-15°, where a pixel of the feet is 15-25 cm)
    inputs: {scene: scene, registration: registration, track: link, hypotheses: detect, poses: init,
             motion_model: motion_model}
    params: {stature_sigma: 0.046}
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
  overlay:
    uses: export/overlay
    inputs: {scene: scene, poses: refine, registration: registration, folder: out}
  contact_sheet:
    uses: export/contact_sheet
    inputs: {scene: scene, poses: refine, registration: registration, track: link, folder: out}
  trajectory:
    uses: export/trajectory
    inputs: {poses: refine, scene: scene, track: link, folder: out}
  sideview:
    uses: export/sideview
    inputs: {poses: refine, scene: scene, folder: out}
  table:
    uses: export/table
    inputs: {poses: refine, scene: scene, folder: out}
  bvh:
    uses: export/bvh
    inputs: {poses: refine, scene: scene, motion_model: motion_model, folder: out}
  out:
    uses: export/folder
    inputs: {scene: scene}
    params: {path: out/golf}
