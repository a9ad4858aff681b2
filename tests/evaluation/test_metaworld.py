"""Meta-World expert episodes as perception input (evaluation/datasets/metaworld.py).

Skipped where Meta-World is not installed (``pip install metaworld==3.1.1``) or MuJoCo
cannot render here (no EGL/OSMesa). Episodes are small (160x120) and recorded once per module.
"""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
import pytest

from evaluation.datasets import metaworld as mw
from evaluation.episodes import detect_frames, event_chain_of, event_labels, fit_profile
from evaluation.predicates import confusions, summarise
from evaluation.truth import ABOVE_HEIGHT, OVER_RADIUS, fixed_contacts, ground_truth, replayed_footprints
from kb.errors import PerceptionError
from perception.relations import CONTACT, DSR, SSR
from perception.tracking import build_tracks

SIZE = (160, 120)


def _record(task: str, seed: int = 0, **kwargs) -> mw.Episode:
    pytest.importorskip("metaworld")
    try:
        return mw.record_episode(task, seed, size=SIZE, **kwargs)
    except PerceptionError as exc:  # DataMissing, or MuJoCo cannot render on this machine
        pytest.skip(str(exc))


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> object:
    return tmp_path_factory.mktemp("metaworld")


@pytest.fixture(scope="module")
def pick_place(cache) -> mw.Episode:
    return _record("pick-place", cache=cache)


@pytest.fixture(scope="module")
def drawer_open(cache) -> mw.Episode:
    return _record("drawer-open", cache=cache)


def _in_order(phases: list[str], expected: list[str]) -> bool:
    runs = [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p]
    return runs == expected


def test_boxes_lie_inside_the_image(pick_place, drawer_open):
    for episode in (pick_place, drawer_open):
        w, h = episode.recording.width, episode.recording.height
        assert (w, h) == SIZE
        assert len(episode.frames) == len(episode.recording) == len(episode.phases) == len(episode.contacts)
        for frame in episode.recording:
            d = frame.detections
            assert np.all(d.xyxy[:, :2] >= 0) and np.all(d.xyxy[:, 2] <= w) and np.all(d.xyxy[:, 3] <= h)
            assert np.all(d.xyxy[:, 2] > d.xyxy[:, 0]) and np.all(d.confidence == 1.0)
            assert d.mask is not None and d.mask.shape == (len(d), h, w)
            # the box is the mask's extent
            for box, mask in zip(d.xyxy.astype(int), d.mask):
                ys, xs = np.nonzero(mask)
                assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == tuple(box)


def test_gripper_object_and_table_are_found(pick_place):
    assert pick_place.recording.domain == "tabletop"
    seen = [set(f.detections.track) for f in pick_place.recording]
    assert sum("hand" in s for s in seen) >= 0.9 * len(seen)
    assert sum("puck" in s for s in seen) >= 0.9 * len(seen)
    assert all("table" in s for s in seen)
    categories = {t: c for f in pick_place.recording for t, c in zip(f.detections.track, f.detections.category)}
    assert categories == {"hand": "gripper", "puck": "puck", "table": "table"}  # a cached episode too


def test_pick_place_phases_and_contacts(pick_place):
    assert pick_place.success
    assert _in_order(pick_place.phases, ["approach", "grasp", "lift", "move", "place", "release", "retreat"])
    held = [c for p, c in zip(pick_place.phases, pick_place.contacts) if p in ("lift", "move", "place")]
    assert all(("hand", "puck") in c for c in held)
    grasp = [c for p, c in zip(pick_place.phases, pick_place.contacts) if p == "grasp"]
    assert any(("hand", "puck") in c for c in grasp)  # the pads close on the puck at the end of grasp
    assert not any(("hand", "puck") in c for c in pick_place.contacts[:3])
    assert ("puck", "table") in pick_place.contacts[-1] and ("hand", "puck") not in pick_place.contacts[-1]
    # ground-truth positions: the puck ends on the table, where it was lifted from, away from where it started
    puck = pick_place.positions["puck"]
    assert puck.shape == (len(pick_place.frames), 3)
    assert abs(puck[-1, 2] - puck[0, 2]) < 0.01 and np.linalg.norm(puck[-1, :2] - puck[0, :2]) > 0.1
    lifted = np.array([p in ("move",) for p in pick_place.phases])
    assert puck[lifted, 2].min() > puck[0, 2] + 0.02


def test_drawer_open_phases(drawer_open):
    assert drawer_open.success
    assert _in_order(drawer_open.phases, ["approach", "open", "retreat"])
    opened = [c for p, c in zip(drawer_open.phases, drawer_open.contacts) if p == "open"]
    assert any(("drawer", "hand") in c for c in opened)
    assert any("drawer" in f.detections.track for f in drawer_open.recording)


def test_same_seed_same_episode_and_cache(cache, pick_place):
    again = _record("pick-place", cache=False)
    assert again.phases == pick_place.phases and again.contacts == pick_place.contacts
    for a, b in zip(again.recording, pick_place.recording):
        assert list(a.detections.track) == list(b.detections.track)
        np.testing.assert_array_equal(a.detections.xyxy, b.detections.xyxy)
    cached = _record("pick-place", cache=cache)
    assert cached.phases == pick_place.phases and cached.contacts == pick_place.contacts
    np.testing.assert_array_equal(cached.frames[10], pick_place.frames[10])
    np.testing.assert_array_equal(cached.positions["puck"], pick_place.positions["puck"])
    other = _record("pick-place", seed=1, steps=20, cache=False)
    assert not np.allclose(other.positions["puck"][0], pick_place.positions["puck"][0])


def test_button_press_is_pressed(cache):
    episode = _record("button-press-topdown", cache=cache)
    assert "press" in episode.phases and episode.phases[0] == "approach" and episode.phases[-1] == "retreat"
    assert {"hand", "button", "button_box", "table"} <= set(episode.entities)


def test_missing_metaworld_names_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "metaworld", None)  # makes `import metaworld` fail
    with pytest.raises(mw.DataMissing, match="pip install metaworld"):
        mw.record_episode("push", 0, cache=False)


def test_unknown_task():
    with pytest.raises(ValueError, match="pick-place"):
        mw.record_episode("juggle", 0)


# ---- the simulator's relations and the input paths (evaluation/truth.py, episodes.py) -------------


def test_ground_truth_relations_follow_the_simulator(pick_place):
    tracks = build_tracks(pick_place.recording)
    gt = ground_truth(pick_place, tracks)
    hand, puck, table = (tracks.ids.index(n) for n in ("hand", "puck", "table"))
    touching = gt.contact[:, hand, puck] == CONTACT["T"]
    assert touching.tolist() == [("hand", "puck") in c for c in pick_place.contacts]
    assert (gt.contact[:, hand, hand] == CONTACT["UNK"]).all() and (gt.contact_conf[:, hand, puck] == 1).all()
    # the puck rests on the table at the start and at the end, and is above it while moved
    assert gt.ssr[0, puck, table] == SSR["on"] and gt.ssr[-1, puck, table] == SSR["on"]
    moved = np.array([p == "move" for p in pick_place.phases])
    assert (gt.ssr[moved, puck, table] == SSR["above"]).all()
    # carried: the hand and the puck move together; the hand comes close before it touches
    assert (gt.dsr[moved, hand, puck] == DSR["moving_together"]).mean() > 0.8
    first = int(np.argmax(touching))
    assert (gt.dsr[:first, hand, puck] == DSR["getting_close"]).any()


def test_fixtures_standing_on_the_table_touch_it_in_the_truth(drawer_open, pick_place):
    # MuJoCo never tests two world-welded bodies against each other: the cabinet's contact with the
    # table comes from its geometry (2 cm into the table top), for every frame; the puck's from MuJoCo
    assert all(("cabinet", "table") not in c for c in drawer_open.contacts)
    assert fixed_contacts("drawer-open", 0)[0] == {("cabinet", "table")}
    assert fixed_contacts("pick-place", 0)[0] == set()
    tracks = build_tracks(drawer_open.recording)
    gt = ground_truth(drawer_open, tracks)
    cabinet, table = tracks.ids.index("cabinet"), tracks.ids.index("table")
    assert (gt.contact[:, cabinet, table] == CONTACT["T"]).all() and (gt.ssr[:, cabinet, table] == SSR["on"]).all()
    shifted = replace(drawer_open, seed=3)  # another seed's reset puts the cabinet elsewhere
    with pytest.raises(ValueError, match="not the recorded scene"):
        ground_truth(shifted, tracks)


def test_a_hand_over_a_large_part_is_above_it_in_the_truth(cache, drawer_open):
    # drawer-close starts with the drawer out and the hand over its front: farther than OVER_RADIUS
    # from the drawer's centre of mass, but over its footprint (the extent of its collision geoms)
    episode = _record("drawer-close", cache=cache)
    feet = replayed_footprints(episode)["drawer"]
    hand_at, drawer_at = episode.positions["hand"], episode.positions["drawer"]
    assert (feet[:, 2:] - feet[:, :2] > 2 * OVER_RADIUS).any(1).all()      # wider than the radius's disc
    over = np.all((hand_at[:, :2] >= feet[:, :2]) & (hand_at[:, :2] <= feet[:, 2:]), -1)
    far = np.linalg.norm(hand_at[:, :2] - drawer_at[:, :2], axis=1) > OVER_RADIUS
    higher = hand_at[:, 2] - drawer_at[:, 2] >= ABOVE_HEIGHT
    apart = np.array([("drawer", "hand") not in c for c in episode.contacts])
    tracks = build_tracks(episode.recording)
    frames = np.flatnonzero((over & far & higher & apart)[tracks.frames])
    assert len(frames) >= 5
    gt = ground_truth(episode, tracks)
    hand, drawer = tracks.ids.index("hand"), tracks.ids.index("drawer")
    assert (gt.ssr[frames, hand, drawer] == SSR["above"]).all() and (gt.ssr[frames, drawer, hand] == SSR["below"]).all()
    # the footprints come from a replay, checked against the recording: another episode's is refused
    with pytest.raises(ValueError, match="does not follow"):
        replayed_footprints(replace(drawer_open, task="drawer-close"))


def test_every_path_gives_a_labelled_event_chain(pick_place):
    for path, noise in (("truth", "clean"), ("masks", "clean"), ("masks", "high")):
        chain = event_chain_of(pick_place, path, noise=noise, seed=1)
        assert chain.domain == "tabletop"
        labels = event_labels(chain, pick_place)
        assert len(labels) == len(chain.events) >= 3 and set(labels) <= set(pick_place.phases)
    with pytest.raises(ValueError, match="colour profile"):
        event_chain_of(pick_place, "video")
    with pytest.raises(ValueError, match="unknown path"):
        event_chain_of(pick_place, "lidar")


def test_the_video_path_finds_the_gripper_by_its_fitted_colours(pick_place, drawer_open):
    profile = fit_profile([drawer_open])  # fitted on another episode
    assert {"gripper", "table"} <= set(profile.ranges)
    found = detect_frames(pick_place, profile)
    assert sum("gripper" in f.detections.category for f in found) >= 0.8 * len(found)


def test_predicate_confusions_count_every_ordered_pair_and_frame(pick_place):
    counts = confusions(pick_place)
    frames, m = len(pick_place.recording), 3
    assert all(c.sum() == frames * m * (m - 1) for c in counts.values())
    summary = summarise(counts)
    for kind, s in summary.items():
        assert 0 < s["coverage"] <= 1 and 0 <= s["accuracy"] <= 1, kind


def test_episodes_render_metric_depth_with_their_camera(pick_place):
    cam = pick_place.intrinsics
    h, w = pick_place.frames[0].shape[:2]
    assert cam is not None and cam.fx > 0 and (cam.cx, cam.cy) == ((w - 1) / 2, (h - 1) / 2)
    assert len(pick_place.depth) == len(pick_place.frames) and pick_place.depth[0].shape == (h, w)
    # the camera looks down 30 degrees: the world's up is mostly -y in camera coordinates
    assert cam.up[1] < -0.8 and abs(cam.up[0]) < 1e-6
    # the puck's pixels lie about as far from the camera as the puck's centre does
    frame = pick_place.recording.frames[0].detections
    puck = list(frame.track).index("puck")
    depth = np.nanmedian(pick_place.depth[0][frame.mask[puck]])
    assert 0.5 < depth < 2.0


def test_the_rgbd_path_reads_relations_from_depth(pick_place):
    counts = confusions(pick_place, "rgbd")
    frames, m = len(pick_place.recording), 3
    assert all(c.sum() == frames * m * (m - 1) for c in counts.values())
    assert summarise(counts)["contact"]["coverage"] == 1.0   # a hand and a table: 2D says UNK, depth does not
    chain = event_chain_of(pick_place, "rgbd")
    assert any(r.source == "depth" for e in chain.events for r in e.relations)
