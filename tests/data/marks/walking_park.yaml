# Hand-marked person boxes of ../shared/videos/walking_park.mp4 (722x406, 299 frames; fjcg-mx/
# filtro-particulas, MIT). Read off 2x zooms of the frames with a 10 px grid (video helper, 2026-12-18):
# box = (u0, v0, u1, v1) pixels of the original video, hair top to shoe soles, hands and feet included.
# visible: false where the person is mostly hidden (the tree trunk around frame 93; the foliage near the
# camera from frame ~186 on), with the box of what is seen or left out.
clip: walking_park.mp4
frames:
  - {frame: 0,   box: [590, 77, 642, 209]}
  - {frame: 25,  box: [561, 79, 625, 221]}
  - {frame: 50,  box: [523, 78, 592, 228]}
  - {frame: 75,  box: [492, 81, 547, 242]}
  - {frame: 93,  box: [452, 80, 512, 245], visible: false}   # behind the trunk: arms on both sides only
  - {frame: 110, box: [400, 72, 471, 258]}
  - {frame: 120, box: [364, 73, 452, 262]}
  - {frame: 130, box: [347, 68, 408, 266]}
  - {frame: 150, box: [258, 64, 348, 277]}
  - {frame: 165, box: [216, 63, 280, 280]}                   # shins behind leaves, still seen
  - {frame: 180, box: [148, 65, 212, 285]}                   # upper body through the foliage, legs hidden
  - {frame: 195, visible: false}                             # a blue patch through the foliage
  - {frame: 230, visible: false}
  - {frame: 270, visible: false}
