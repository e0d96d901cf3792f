# camera.yaml for ../shared/videos/golfdb_swing.mp4 (GolfDB test_video.mp4, CC BY-NC 4.0;
# McNally et al., CVPR Workshops 2019). The clip is not copied here: 'video' points at ../shared.
#
# There is no calibration for this clip. The numbers below are an estimate (docs/scenes.md):
# - focal_px 700: the golfer (about 1.6 m at address) spans ~315 px at ~3.7 m; 700 px puts him there;
# - the horizon (far edge of the fairway against the trees) is at v ~ 188 px, so the camera looks
#   4.7 deg down; a camera height of 1.35 m then puts the feet (v = 430 and 462) 0.45 m
#   apart in depth, a normal stance width (a consistency check of height and focal length);
# - ground frame: origin between the golfer's feet, X to the image right, Y away from the camera,
#   metres. The five points below are that ground plane seen by the estimated camera in frame 0.
name: golfdb_swing
video: ../../../shared/videos/golfdb_swing.mp4
fps: 29.97
width: 354
height: 492
focal_px: 700
static_camera: true
ground:
  ref_frame: 0
  points:
    - {image: [33.2, 477.4], ground: [-0.60, -0.40]}
    - {image: [289.5, 477.4], ground: [0.60, -0.40]}
    - {image: [326.6, 330.3], ground: [1.50, 3.00]}
    - {image: [11.5, 330.3], ground: [-1.50, 3.00]}
    - {image: [165.9, 391.0], ground: [0.00, 1.00]}
