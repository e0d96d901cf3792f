# Hand-marked key postures of ../shared/videos/golfdb_swing.mp4 (354x492, 264 frames, 29.97 fps; GolfDB
# test_video, CC BY-NC 4.0; the video is not in the repository). Marked by the golf helper on 2026-12-18 by
# looking at contact sheets of the frames (every frame 56-87, 108-123 and 176-207) and the frame
# differences around the club head and the upper body:
# - address: the last frame before the take-away; the club head rests behind the ball until about frame 67
#   and has moved by 71-72 (tests/detect/test_golf_clip.py marks the hold 0-70);
# - top: the club furthest back behind the head, frames 117-120 (the hands highest 115-118), before it
#   starts down at 122-123;
# - finish: the club comes over the shoulder by 186 and settles until about 198-200 (held to ~244);
#   tests/detect/test_golf_clip.py marks it reached at 194.
# A retained key posture within `tolerance` frames of its mark is right.
clip: golfdb_swing.mp4
tolerance: 3
keys:
  address: 67
  top: 118
  finish: 198
