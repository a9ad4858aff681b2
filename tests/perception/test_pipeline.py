"""Tracking, event boundaries, noise, video files, and the pipeline end to end on the scene."""

from __future__ import annotations

import numpy as np
import pytest

from kb import KnowledgeBase, MediaError, Options, Reasoner
from perception.config import PerceptionConfig
from perception.detections import Detections, Frame, Recording
from perception.events import debounce
from perception.noise import LEVELS, degrade
from perception.perceive import detect_video, perceive
from perception.scenes import Scene
from perception.tracking import assign_ids, build_tracks, score_level
from perception.video import Video, write_video

EXPECTED = ["approach", "grasp", "lift", "move", "place", "release", "retreat"]


@pytest.fixture(scope="module")
def reasoner():
    return Reasoner(KnowledgeBase.load("kitchen"))


def primitives(reasoner, chain) -> list[str]:
    segments = reasoner.decide(chain, Options(horizon=1)).segments
    return [s.primitive for s in segments if s.primitive != "idle"]


def _untracked(recording: Recording) -> Recording:
    frames = [Frame(f.index, Detections(f.detections.xyxy, f.detections.confidence, f.detections.category,
                                        mask=f.detections.mask), f.time) for f in recording.frames]
    return Recording(recording.width, recording.height, frames, recording.fps)


# ---- tracking ---------------------------------------------------------------------------------


def test_tracking_keeps_ids_through_motion_and_a_gap():
    recording = _untracked(Scene().recording())
    recording.frames[100].detections = recording.frames[100].detections[np.array([False, True, True])]  # hand missed
    recording.frames[101].detections = recording.frames[101].detections[np.array([False, True, True])]
    ids = assign_ids(recording)
    assert all(set(f) <= {"hand_1", "cup_1", "table_1"} for f in ids)
    tracks = build_tracks(recording)
    assert tracks.ids == ["hand_1", "cup_1", "table_1"]
    hand = tracks.ids.index("hand_1")
    assert tracks.observed[100:102, hand].all()                     # the gap is bridged...
    assert tracks.score[100, hand] < tracks.score[99, hand]          # ...with less confidence


def test_tracking_does_not_swap_two_crossing_objects():
    frames = []
    for f in range(30):  # two cups cross: one moves right, one left, different heights
        a = [10 + 10 * f, 100, 50 + 10 * f, 140]
        b = [310 - 10 * f, 130, 350 - 10 * f, 170]
        frames.append(Frame(f, Detections(np.array([b, a] if f % 2 else [a, b], np.float32), [0.9, 0.9],
                                          ["cup", "cup"]), f / 30))
    ids = assign_ids(Recording(640, 480, frames, 30.0))
    first = {tuple(frames[0].detections.xyxy[i]): ids[0][i] for i in range(2)}
    for f in range(1, 30):
        for i in range(2):
            going_right = frames[f].detections.xyxy[i, 1] == 100
            assert ids[f][i] == (first[(10.0, 100.0, 50.0, 140.0)] if going_right else first[(310, 130, 350, 170)])


# ---- events ------------------------------------------------------------------------------------


def test_debounce_ignores_flicker_and_keeps_a_lasting_change():
    raw = np.array([[0, 0, 1, 0, 0, 1, 1, 1, 1, 1]]).T  # a one-frame flicker, then a lasting change
    conf = np.full(raw.shape, 0.9)
    clean, starts = debounce(raw, conf, unknown=9, min_frames=3, unk_frames=10, tau=0.5)
    assert clean[:, 0].tolist() == [0, 0, 0, 0, 0, 1, 1, 1, 1, 1]
    assert np.flatnonzero(starts[:, 0]).tolist() == [5]


def test_debounce_needs_confidence():
    raw = np.array([[0, 1, 1, 1, 1, 1]]).T
    clean, _ = debounce(raw, np.full(raw.shape, 0.3), unknown=9, min_frames=3, unk_frames=10, tau=0.5)
    assert clean[:, 0].tolist() == [0] * 6


@pytest.mark.parametrize("level", ["low", "medium"])
def test_jittered_tracks_do_not_make_an_event_per_frame(reasoner, level):
    clean = perceive(Scene().recording())
    noisy = perceive(degrade(Scene().recording(), level, seed=1))
    frames = Scene().frame_count
    assert len(noisy.events) < frames / 4, len(noisy.events)
    assert len(clean.events) <= 15


def _scaled(recording: Recording, factor: float) -> Recording:
    frames = [Frame(f.index, Detections(f.detections.xyxy, f.detections.confidence * factor, f.detections.category,
                                        f.detections.track, f.detections.mask), f.time) for f in recording.frames]
    return Recording(recording.width, recording.height, frames, recording.fps)


def _states(chain) -> list[tuple[int, set[tuple[str, str, str, str]]]]:
    return [(e.frame, {(r.type, r.subject, r.object, r.value) for r in e.relations}) for e in chain.events]


@pytest.mark.parametrize("scores, quantile, level", [
    ([0.9, 0.95, 1.0, 1.0], 0.9, 1.0), ([0.6, 0.6, 0.6], 0.9, 0.6), ([0.5, 0.7], 0.0, 1.0),
    ([0.0, 0.0], 0.9, 1.0), ([0.2, 0.4, 0.6, 0.8], 0.5, 0.5)])
def test_score_level_is_a_quantile_of_the_scores_at_most_one(scores, quantile, level):
    assert score_level(np.array(scores, np.float32), quantile) == pytest.approx(level)


def test_a_scale_common_to_every_score_changes_no_event_value_or_decision(reasoner):
    # a detector less sure of everything (poor light; perception.noise's factor): the thresholds are
    # read against the recording's score level and the KB scores relative to the state's, so the
    # scale cancels end to end
    clean = Scene().recording()
    scaled = _scaled(clean, 0.55)
    assert _states(perceive(scaled)) == _states(perceive(clean))
    assert primitives(reasoner, perceive(scaled)) == EXPECTED
    # read as given (level_quantile 0, the paper's tau_event), 5 of the scene's 12 events fall under it
    absolute = PerceptionConfig(level_quantile=0)
    assert len(perceive(scaled, absolute).events) < len(perceive(clean, absolute).events)
    assert primitives(reasoner, perceive(scaled, absolute)) == []


# ---- noise ---------------------------------------------------------------------------------------


def test_noise_is_deterministic_and_graded():
    rec = Scene().recording()
    a, b = degrade(rec, "medium", seed=7), degrade(rec, "medium", seed=7)
    assert all(np.array_equal(x.detections.xyxy, y.detections.xyxy) for x, y in zip(a.frames, b.frames))
    kept = {level: sum(len(f.detections) for f in degrade(rec, level, seed=3).frames) for level in LEVELS}
    assert kept["clean"] > kept["low"] > kept["medium"] > kept["high"]
    with pytest.raises(ValueError, match="unknown noise level"):
        degrade(rec, "extreme")


# ---- video ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("suffix", [".mp4", ".avi", ".mkv", ".webm"])
def test_video_write_read_round_trip(tmp_path, suffix):
    scene = Scene(320, 240)
    frames = [scene.render(i / 30) for i in range(0, 60, 6)]
    path = write_video(tmp_path / f"clip{suffix}", frames, 5.0)
    with Video.open(path) as video:
        assert (video.width, video.height) == (320, 240)
        read = [f for _, _, f in video.frames()]
    assert len(read) == len(frames)
    assert np.abs(read[3].astype(int) - frames[3].astype(int)).mean() < 12  # lossy codecs, same picture


def test_video_sampling(tmp_path):
    path = write_video(tmp_path / "clip.avi", [np.full((48, 64, 3), i, np.uint8) for i in range(30)], 30.0)
    with Video.open(path) as video:
        assert [i for i, _, _ in video.frames(stride=10)] == [0, 10, 20]
    with Video.open(path) as video:
        assert [i for i, _, _ in video.frames(fps=5)] == [0, 6, 12, 18, 24]


@pytest.mark.parametrize(("content", "reason"), [
    (b"", "not a decodable video"), (b"\x00garbage" * 64, "not a decodable video"),
])
def test_corrupt_video_is_rejected_naming_the_file(tmp_path, content, reason):
    path = tmp_path / "broken.mp4"
    path.write_bytes(content)
    with pytest.raises(MediaError, match=reason) as info:
        Video.open(path)
    assert str(path) in str(info.value)


def test_unsupported_and_missing_video(tmp_path):
    with pytest.raises(MediaError, match=r"unsupported video type \.gif"):
        Video.open(tmp_path / "a.gif")
    with pytest.raises(MediaError, match="no such file"):
        Video.open(tmp_path / "a.mp4")


# ---- end to end ------------------------------------------------------------------------------------


@pytest.mark.parametrize("scene", [Scene(), Scene(320, 240), Scene(1280, 960), Scene(fps=15), Scene(fps=60)],
                         ids=["640x480", "320x240", "1280x960", "15fps", "60fps"])
def test_the_scene_is_understood_at_any_size_and_rate(reasoner, scene):
    assert primitives(reasoner, perceive(_untracked(scene.recording()))) == EXPECTED


def test_masks_give_the_same_understanding(reasoner):
    assert primitives(reasoner, perceive(Scene().recording(masks=True))) == EXPECTED


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_low_noise_keeps_the_manipulation(reasoner, seed):
    # dropout, jitter and lowered confidences (perception.noise "low"); the robustness curve over all
    # levels is an experiment of the evaluation, not a test. Kept: the clean sequence, in
    # order, less at most one primitive (the relative scoring finds `move` where the paper's misses
    # it, and on seed 1 also decides two spurious relation flips; README, "Scoring that degrades")
    found = primitives(reasoner, perceive(degrade(Scene().recording(), "low", seed=seed)))
    assert found[:2] == ["approach", "grasp"] and _in_order(EXPECTED, found) >= len(EXPECTED) - 1, found


def _in_order(a: list[str], b: list[str]) -> int:
    """The length of the longest common subsequence of a and b."""
    row = [0] * (len(b) + 1)
    for x in a:
        prev = 0
        for j, y in enumerate(b, 1):
            prev, row[j] = row[j], prev + 1 if x == y else max(row[j], row[j - 1])
    return row[-1]


def test_video_through_the_colour_segmenter(reasoner, tmp_path):
    from perception.detectors.objects import ColourRange, ObjectSegmenter, Profile
    scene = Scene()
    path = write_video(tmp_path / "clip.avi", (scene.render(i / scene.fps) for i in range(scene.frame_count)),
                       scene.fps)
    profile = Profile({"hand": (ColourRange((5, 60, 190), (20, 130, 255)),),
                       "cup": (ColourRange((100, 180, 90), (115, 240, 200)),),
                       "table": (ColourRange((10, 135, 130), (20, 185, 190)),)},
                      {"hand": 1, "cup": 1, "table": 1})
    recording = detect_video(path, ObjectSegmenter(profile))
    assert len(recording) == scene.frame_count
    chain = perceive(recording)
    assert {o.id for o in chain.objects} == {"hand_1", "cup_1", "table_1"}
    assert primitives(reasoner, chain) == EXPECTED
