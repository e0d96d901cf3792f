# The full method on walking (DESIGN.md steps 1-10), out of the box: an embedded synthetic scene driven
# by the shipped walking model (no ../shared needed), 200 frames at 320x240, a camera that follows the
# walker around a circle. Run from the repository root:
#     keypose-flow run pipelines/walking.yaml
# Files (overlay.mp4, contact_sheet.png, trajectory.png, sideview.*, poses.csv/json, poses.bvh) go to
# out/walking/ (--set out.path=DIR moves them all); every artefact is in the cache. Swap any stage, e.g.
#     keypose-flow run pipelines/walking.yaml --swap refine=refiner/particle
# A scene bundle of your own (frames, camera.yaml; no ground truth needed):
#     keypose-flow run pipelines/walking.yaml --swap scene=source/video --set scene.bundle=PATH
# gets the same person-first chain as a video alone (docs/video.md): source/video resizes the frames so
# the person's box is ~72 px tall, persons/hog tracks her, the detector searches only near her box at
# its scale with front and back views too (walks towards / away from the camera), and filter/person_track
# keeps the hypotheses on her track.
name: walking
stages:
  scene:
    uses: source/synthetic
    params: {activity: walking, driver: model, n_frames: 200, width: 320, height: 240, path: circle,
             radius: 5.0, seed: 0}
  motion_model:
    uses: motion_model/pca
    params: {activity: walking, components: 5, shipped: always}
  persons:
    uses: persons/hog
    inputs: {scene: scene}
  templates:
    uses: templates/spatiotemporal
    inputs: {motion_model: motion_model}
    params: {keys: [left_front], views: eight}
  detect:
    uses: detector/chamfer
    inputs: {scene: scene, templates: templates, persons: persons}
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
  place:
    uses: placement/ground_contact
    # the person's size and the depth from where the feet touch the ground (docs/placement.md)
    inputs: {scene: scene, registration: registration, poses: init, motion_model: motion_model,
             background: background}
  appearance:
    uses: appearance/part_histograms
    inputs: {scene: scene, registration: registration, poses: place, track: link}
  refine:
    uses: refiner/nelder_mead
    inputs: {scene: scene, registration: registration, track: link, motion_model: motion_model,
             poses: place, background: background, appearance: appearance}
  evaluate:
    uses: evaluate/groundtruth
    inputs: {scene: scene, poses: refine, track: link, hypotheses: on_track, motion_model: motion_model,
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
    params: {path: out/walking}
