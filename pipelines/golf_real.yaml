# The golf method on the real clip ../shared/videos/golfdb_swing.mp4 (GolfDB test_video.mp4, McNally et
# al. 2019, CC BY-NC 4.0; not copied into the repository) with the estimated camera of
# examples/golfdb_swing/camera.yaml. No ground truth: judge the overlay and the contact sheet by eye.
# The frames are halved (golfer ~160 px tall) and the detector sees them at 0.6 of that (~95 px); the
# templates are sized for it from the camera.
#     keypose-flow run pipelines/golf_real.yaml
name: golf_real
stages:
  scene:
    uses: source/video
    params: {bundle: examples/golfdb_swing, activity: golf, scale: 0.5}
  motion_model:
    uses: motion_model/pca
    params: {activity: golf, components: 5, shipped: never}
  templates:
    uses: templates/spatiotemporal
    # the camera of camera.yaml decides elevations, distance and scales; image_scale = detect's resize
    inputs: {motion_model: motion_model, scene: scene}
    params: {keys: [address, top, finish], views: eight, scale_step: 1.05, image_scale: 0.6}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates}
    params: {resize: 0.6}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    # the real clip keeps each key's own view: with view_interpolation and one_stance (golf.yaml),
    # golf_video.yaml's projected pelvis left the hand-marked box on 3 of 11 marked frames (150, 170, 210; 0 before),
    # docs/notes/2026-12-18e-golf.md
    inputs: {hypotheses: detect, registration: registration, scene: scene, motion_model: motion_model}
    params: {one_stance: false}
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
  overlay:
    uses: export/overlay
    inputs: {scene: scene, poses: refine, registration: registration, folder: out}
    params: {draw_groundtruth: false}
  contact_sheet:
    uses: export/contact_sheet
    inputs: {scene: scene, poses: refine, registration: registration, track: link, folder: out}
    params: {n_frames: 10, cols: 5, thumb_width: 120}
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
    # every export writes to out/<scene name>/ (golfdb_swing); --set out.path=DIR moves them all
