# A user's own golf swing, no camera.yaml, no ground truth, no hand tuning (static camera):
#     keypose-flow video CLIP --activity golf                (the front door: keypose_flow/commands/video.py)
#     keypose-flow run pipelines/golf_video.yaml --set scene.video=CLIP
# The golfer is found first (HOG pedestrian detector; a golfer stays in place, so one box holds for the
# clip), the frames are resized so he is ~95 px tall (golf's templates are sized from the camera), the camera is
# estimated from his box (assumed stature 1.70 m; a static camera does not determine the focal length,
# which is assumed and said so), hypotheses off the golfer are dropped, and every export goes to
# out/<clip name>/ (--set out.path=DIR moves them all). Reference: docs/video.md.
name: golf_video
stages:
  scene:
    uses: source/video
    # activity golf: walking's keep_px range does not apply, the golfer is always fitted to fit_person_px
    params: {video: "", activity: golf, fit_person_px: 95, person_hold: true, person_width_factor: 0.7}
  persons:
    uses: persons/hog
    inputs: {scene: scene}
  motion_model:
    uses: motion_model/pca
    params: {activity: golf, components: 5, shipped: always}
  templates:
    uses: templates/spatiotemporal
    # the estimated camera decides elevations, distance and scales (keypose_flow/detect/bank_camera.py)
    inputs: {motion_model: motion_model, scene: scene}
    params: {keys: [address, top, finish], views: eight, scale_step: 1.05}
  detect:
    uses: detector/chamfer
    # searches only near the golfer's box, at the scale it implies (as walking_video.yaml)
    inputs: {scene: scene, templates: templates, persons: persons}
  on_track:
    uses: filter/person_track
    inputs: {hypotheses: detect, persons: persons}
  registration:
    uses: registration/static
    inputs: {scene: scene}
  link:
    uses: linker/golf_pair
    # one frame heading per swing (one_stance, the feet stay planted), but no view interpolation (no
    # templates input): with it the real clip's projected pelvis left the hand-marked box on 3 of 11
    # marked frames; with one_stance alone 11 of 11 inside, and the lowest joint nearer the marked soles on
    # all 11 (docs/notes/2026-12-18e-golf.md)
    inputs: {hypotheses: on_track, registration: registration, scene: scene, motion_model: motion_model}
  init:
    uses: initializer/interpolate
    inputs: {track: link, motion_model: motion_model, registration: registration}
  size:
    uses: placement/golf_size
    # the golfer's size from the linked keys' template heights at the camera's depth
    # (keypose_flow/placement/golf.py; docs/detect.md)
    inputs: {scene: scene, registration: registration, track: link, hypotheses: on_track, poses: init,
             motion_model: motion_model}
  background:
    uses: background/static_median
    inputs: {scene: scene}
  appearance:
    uses: appearance/part_histograms
    inputs: {scene: scene, registration: registration, poses: size, track: link}
  refine:
    uses: refiner/nelder_mead
    params: {foot_contact: true}
    inputs: {scene: scene, registration: registration, track: link, motion_model: motion_model,
             poses: size, background: background, appearance: appearance}
  check:
    uses: check/sanity
    inputs: {scene: scene, poses: refine, persons: persons, registration: registration, track: link}
    params: {activity: golf, hold_ends: true}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: link, hypotheses: on_track, registration: registration}
  out:
    uses: export/folder
    inputs: {scene: scene}
    params: {path: "out/{scene}"}
  overlay:
    uses: export/overlay
    inputs: {scene: scene, poses: check, registration: registration, folder: out}
    params: {draw_groundtruth: false}
  contact_sheet:
    uses: export/contact_sheet
    inputs: {scene: scene, poses: check, registration: registration, track: link, folder: out}
  trajectory:
    uses: export/trajectory
    inputs: {poses: check, scene: scene, track: link, folder: out}
  sideview:
    uses: export/sideview
    inputs: {poses: check, scene: scene, folder: out}
  table:
    uses: export/table
    inputs: {poses: check, scene: scene, folder: out}
  bvh:
    uses: export/bvh
    inputs: {poses: check, scene: scene, motion_model: motion_model, folder: out}
  poses_2d:
    uses: export/poses_2d
    inputs: {poses: check, scene: scene, registration: registration, folder: out}
