"""The settings of the person tracker and of the on-track filter, apart from :mod:`keypose_flow.persons`
so that a stage's parameters can be declared (and a cached rerun decided) without importing the
tracker itself (tests/engine/test_speed.py)."""
from __future__ import annotations

from dataclasses import dataclass

from .params import param

__all__ = ["PersonConfig", "OnTrackConfig"]


@dataclass
class PersonConfig:
    """Settings of :func:`track_person`."""

    full_every: int = param(10, "frames between whole-frame person searches (more for long clips: at most "
                                "max_full_searches)")
    max_full_searches: int = param(16, "at most this many whole-frame searches per clip")
    full_height: int = param(320, "height of the copy searched over the whole frame, pixels (people "
                                  "shorter than ~0.23 of it are missed there but found around the track; "
                                  "400 finds more of the small ones and more distractors: on the 16 "
                                  "training scenes of the stress world the target was right in 0.53 of the "
                                  "frames against 0.71 at 320)")
    roi_every: int = param(3, "frames between searches around the target track")
    scale_step: float = param(1.1, "HOG pyramid factor between levels")
    hit_threshold: float = param(0.0, "SVM score a HOG window must exceed")
    retry_threshold: float = param(-0.6, "when no track is seen in at least retry_min_searches whole-frame "
                                         "searches, they are searched again with this SVM threshold (rendered "
                                         "or unusual people score below 0)")
    roi_threshold: float = param(-0.6, "SVM threshold of the searches around the target (a small window at "
                                       "her scale, near where she is expected: a weaker response suffices)")
    roi_score_weight: float = param(0.02, "the searches around the target keep the detection nearest the "
                                          "predicted box (centre distance / height + |log height ratio|); "
                                          "the SVM score, times this, only breaks near-ties (the strongest "
                                          "response near her may be someone else: a person standing "
                                          "behind, a passer-by)", low=0)
    roi_max_offset: float = param(0.5, "a search around the target accepts a detection whose centre lies "
                                       "within this fraction of the HOG window's height of the predicted "
                                       "one (0.3 lost the static train walker w33: her detections stray "
                                       "from the interpolated prior)", low=0, low_open=True)
    retry_min_searches: int = param(3, "see retry_threshold")
    max_skip: int = param(2, "whole-frame searches a track may miss and still continue")
    link_appearance: float = param(0.0, "weight of a colour term in the linking of the whole-frame sightings: "
                                        "the Bhattacharyya distance (0-1) between a sighting's hue-saturation "
                                        "histogram and its track's, added to the position cost (box heights); "
                                        "0: positions only (the default). 2 was measured on the stress world "
                                        "and not adopted: w43 right 0.57 -> 0.94, but w38 0.63 -> 0.47 and "
                                        "49 -> 514 mm (docs/notes/2026-12-18d-track.md)", low=0)
    join_max_offset: float = param(0.3, "a candidate track entirely before the target's first whole-frame "
                                         "sighting (or after her last) continues her when its nearest sighting's "
                                         "centre lies within this fraction of the larger person box's height "
                                         "(plus 0.1 per second of gap) of where her own walk puts her then "
                                         "(background frame), the gap is at most 3 s, the heights agree within "
                                         "4/3, one of its sightings articulates and the clothing agrees "
                                         "(persons.tracks.join_continuations; stress world: her continuations "
                                         "0.06-0.30 from the prediction, other people 0.47-0.90); 0: never "
                                         "joined", low=0)
    max_gap: int = param(12, "frames without a detection bridged by interpolation; longer gaps are hidden")
    median_window: int = param(5, "temporal median filter of the detected boxes, detections")
    height_factor: float = param(0.8, "person height / HOG window height")
    centre_offset: float = param(0.02, "person centre below the HOG window centre, fraction of its height")
    width_factor: float = param(0.5, "person width / HOG window width (walking; golf is wider)")
    static: str = param("auto", "static camera: from the image motion ('auto'), or say so",
                        choices=("auto", "yes", "no"))
    static_shift_px: float = param(0.15, "median frame-to-frame background motion under which the camera "
                                         "is static, pixels at 320 px width (walking_park pans 0.43, the "
                                         "golf clip 0.04)")
    static_drift_px: float = param(10.0, "largest accumulated image shift of a static camera over the clip, "
                                        "pixels at 320 px width (a slow pan exceeds it)")
    hold: bool = param(False, "the person stays in place (golf): the median detected box holds in every "
                              "frame")
    foreground: bool = param(True, "static camera: background subtraction (MOG2) fills frames HOG missed")
    min_track_detections: int = param(2, "a track needs this many whole-frame detections to be a candidate")
    prefer_moving: bool = param(True, "the target walks: a track that moves against the background (or "
                                      "grows/shrinks) beats a standing person seen as often")
    prefer_articulating: bool = param(True, "the target walks: a track whose detections change shape (legs "
                                            "swinging; a standing person or a sign under camera motion does "
                                            "not) beats one seen as often that does not")
    follow_misses: int = param(3, "past the first / last sighting, the person is followed (searches around "
                                  "her predicted box every roi_every frames) until this many in a row find "
                                  "nobody (0: not followed; never with hold)", low=0)
    articulation_gap: int = param(7, "frames between the two looks at a detection's shape (a quarter gait "
                                     "cycle at 25 fps)", low=1)
    articulation_min: float = param(0.3, "1 - best normalised correlation of a detection's crop with the "
                                         "frame articulation_gap away above which it articulates (rendered "
                                         "walkers 0.4-0.65, standing people 0.01-0.3)", low=0)



@dataclass
class OnTrackConfig:
    """Settings of :func:`on_track`."""

    margin_u: float = param(0.5, "horizontal slack around the box, fraction of its width")
    margin_v: float = param(0.3, "vertical slack of the ground anchor around the box bottom, fraction of "
                                 "its height")
    height_ratio: float = param(1.6, "template height may differ from the box height by this factor")
    hold_frames: int = param(10, "frames a box is held into a run where the person is not found")
    max_off_fraction: float = param(0.5, "warn 'detections_off_track' when the best hypothesis of more than "
                                         "this fraction of the frames with a person box lies off the track")
