# Hand-marked golfer boxes of ../shared/videos/golfdb_swing.mp4 (354x492, 264 frames; GolfDB test_video,
# CC BY-NC 4.0). Read off the frames with a 10 px grid (video helper, 2026-12-18): box = (u0, v0, u1, v1)
# pixels of the original video, the body from head (or raised hands) to shoe soles, the club left out.
clip: golfdb_swing.mp4
frames:
  - {frame: 0,   box: [100, 138, 235, 475]}   # address
  - {frame: 40,  box: [100, 145, 238, 477]}
  - {frame: 80,  box: [96, 145, 238, 478]}    # takeaway
  - {frame: 110, box: [100, 150, 228, 478]}   # top of the backswing
  - {frame: 130, box: [112, 160, 247, 478]}
  - {frame: 150, box: [115, 145, 242, 475]}   # after impact
  - {frame: 170, box: [117, 98, 235, 473]}
  - {frame: 190, box: [102, 92, 218, 470]}    # finish
  - {frame: 210, box: [111, 113, 211, 471]}
  - {frame: 240, box: [102, 105, 218, 470]}
  - {frame: 263, box: [92, 103, 214, 470]}
