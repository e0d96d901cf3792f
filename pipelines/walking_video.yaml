# A user's own walking clip, no camera.yaml, no ground truth, no hand tuning:
#     keypose-flow video CLIP --activity walking            (the front door: keypose_flow/commands/video.py)
#     keypose-flow run pipelines/walking_video.yaml --set scene.video=CLIP
# The person is tracked first (HOG pedestrian detector, linked tracks), the frames are resized so she is
# ~88 px tall (the templates span 64-113 px), the camera is estimated from her boxes (assumed stature
# 1.70 m: --set scene.stature_m=1.62), the key-pose hypotheses off her track are dropped, and every
# export (overlay.mp4, contact_sheet.png, trajectory.png, sideview, poses.csv/json, poses_2d.csv in the
# original video's pixels, poses.bvh) goes to out/<clip name>/ (--set out.path=DIR moves them all).
# Reference: docs/video.md.
name: walking_video
stages:
  scene:
    uses: source/video
    # fitted to 88 px whatever her size (keep_px: [] - tuned on the real clips; walking.yaml's bundles keep a
    # person already inside keep_px, 61-72 px, as she is)
    params: {video: "", fit_person_px: 88, keep_px: []}
  persons:
    uses: persons/hog
    inputs: {scene: scene}
  motion_model:
    uses: motion_model/pca
    params: {activity: walking, components: 5, shipped: always}
  templates:
    uses: templates/spatiotemporal
    inputs: {motion_model: motion_model}
    # front and back views too: people walk towards and away from cameras
    params: {keys: [left_front], views: eight}
  detect:
    uses: detector/chamfer
    # searches only near her box, at the scale it implies
    inputs: {scene: scene, templates: templates, persons: persons}
    params: {top_k: 10}
  on_track:
    uses: filter/person_track
    inputs: {hypotheses: detect, persons: persons}
  registration:
    uses: registration/homography_chain
    inputs: {scene: scene, hypotheses: on_track}
  link:
    uses: linker/viterbi
    inputs: {hypotheses: on_track, registration: registration, scene: scene}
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
  check:
    uses: check/sanity
    inputs: {scene: scene, poses: refine, persons: persons, registration: registration, track: link}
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
    # thumbnails cropped around her on the original frames: big enough to judge the fit by eye
    params: {crop: true}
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
