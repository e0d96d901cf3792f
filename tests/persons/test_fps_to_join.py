"""The clip's frame rate reaches ``track_person`` from both stages that track (the join's gap bound is 3 s,
counted in frames from it: a 50-fps clip dropped to the 25-fps fallback would get a 1.5-s bound)."""
import cv2
import numpy as np
import pytest

import keypose_flow.persons as persons_pkg
from keypose_flow.engine.stage import Context
from keypose_flow_plugins.persons.hog import HogPersons
from keypose_flow_plugins.source.video import VideoSource


class _Seen(Exception):
    """Raised by the stand-in tracker: the test needs only what the stage handed it."""


@pytest.fixture
def seen(monkeypatch):
    got = {}

    def fake(frames, config=None, hint=None, progress=None, fps=None, **kw):
        got["fps"], got["n"] = fps, len(frames)
        raise _Seen

    monkeypatch.setattr(persons_pkg, "track_person", fake)
    return got


def test_persons_hog_passes_the_scene_fps(seen):
    scene = {"frames": np.zeros((6, 48, 64, 3), np.uint8), "fps": 50.0, "scale": 1.0}
    with pytest.raises(_Seen):
        HogPersons().run({"scene": scene}, HogPersons.Params(reuse=False), Context("persons"))
    assert seen["fps"] == 50.0 and seen["n"] == 6


@pytest.mark.parametrize("step", [1, 2])
def test_source_video_passes_the_clip_fps_over_its_step(seen, tmp_path, step):
    clip = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 50.0, (64, 48))
    for i in range(8):
        vw.write(np.full((48, 64, 3), 20 * i, np.uint8))
    vw.release()
    with pytest.raises(_Seen):
        VideoSource().run({}, VideoSource.Params(video=str(clip), step=step), Context("scene"))
    assert seen["fps"] == pytest.approx(50.0 / step)
