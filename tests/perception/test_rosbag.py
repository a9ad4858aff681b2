"""The ROS bag reader, on rosbag1 and rosbag2 bags the test writes itself (rosbags' writers) from
the same synthetic scene as the TUM tests: the bag perceives as the TUM folder of the same frames."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from kb.errors import ChainError
from perception.formats.rgbd import is_rgbd, open_rgbd
from perception.formats.rosbag import is_rosbag, read_rosbag
from perception.perceive import detect_rgbd, perceive
from perception.synthetic import RgbdScene
from service.cli import main
from tests.perception.test_tum import FRAMES, _segmenter, frame_at, make_tum

ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS2 = get_typestore(Stores.ROS2_HUMBLE)


def _header(store, ns: int):
    types = store.types
    stamp = types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    return types["std_msgs/msg/Header"](**({"seq": 0} if store is ROS1 else {}), stamp=stamp, frame_id="camera")


def _image(store, ns: int, pixels: np.ndarray, encoding: str):
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels).view(np.uint8).reshape(-1)
    return store.types["sensor_msgs/msg/Image"](header=_header(store, ns), height=height, width=width,
                                                 encoding=encoding, is_bigendian=0, step=data.size // height, data=data)


def _info(store, ns: int, scene: RgbdScene):
    c = scene.camera
    k = np.array([c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1], np.float64)
    fields = {"d": np.zeros(5), "k": k, "r": np.eye(3).reshape(-1), "p": np.zeros(12)}
    if store is ROS1:
        fields = {name.upper(): value for name, value in fields.items()}
    roi = store.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return store.types["sensor_msgs/msg/CameraInfo"](header=_header(store, ns), height=scene.height, width=scene.width,
                                                      distortion_model="plumb_bob", binning_x=0, binning_y=0, roi=roi,
                                                      **fields)


def make_bag(path, scene: RgbdScene, *, ros1: bool = False, frames: int = FRAMES, offset_ns: int = 4_000_000,
             depth_encoding: str = "16UC1", colour_encoding: str = "rgb8", camera_info: bool = True,
             colour_topic: str = "/camera/color/image_raw",
             depth_topic: str = "/camera/aligned_depth_to_color/image_raw", depth_size: tuple[int, int] | None = None):
    """A bag of the scene as a RealSense driver records it: colour, depth aligned to colour (stamped
    ``offset_ns`` after it) and the colour camera's CameraInfo."""
    store = ROS1 if ros1 else ROS2
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    writer = Writer1(path) if ros1 else Writer2(path, version=8)
    with writer:
        def connection(topic, msgtype):
            return writer.add_connection(topic, msgtype, typestore=store)
        colour = connection(colour_topic, "sensor_msgs/msg/Image")
        depth = connection(depth_topic, "sensor_msgs/msg/Image")
        info = connection("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo") if camera_info else None
        for t in range(frames):
            image, metres = frame_at(scene, t)
            ns = 1_305_031_102 * 10**9 + t * 10**9 // 30
            pixels = cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if colour_encoding == "rgb8" else image
            if depth_encoding == "32FC1":
                d = np.nan_to_num(metres).astype(np.float32)
            else:
                d = np.round(np.nan_to_num(metres) * 1000).astype(np.uint16)
            if depth_size is not None:
                d = cv2.resize(d, depth_size, interpolation=cv2.INTER_NEAREST)
            msgs = [(colour, ns, _image(store, ns, pixels, colour_encoding)),
                    (depth, ns + offset_ns, _image(store, ns + offset_ns, d, depth_encoding))]
            if info is not None:
                msgs.append((info, ns, _info(store, ns, scene)))
            for conn, stamp, msg in msgs:
                writer.write(conn, stamp, serialize(msg, conn.msgtype))
    return path


@pytest.fixture(scope="module")
def scene() -> RgbdScene:
    return RgbdScene.tabletop(320, 240)


@pytest.fixture(scope="module")
def bag2(tmp_path_factory, scene):
    return make_bag(tmp_path_factory.mktemp("ros2") / "take", scene)


@pytest.fixture(scope="module")
def bag1(tmp_path_factory, scene):
    return make_bag(tmp_path_factory.mktemp("ros1") / "take.bag", scene, ros1=True, depth_encoding="32FC1",
                    colour_encoding="bgr8")


@pytest.mark.parametrize("which", ["bag1", "bag2"])
def test_a_bag_reads_its_frames_depth_and_camera(request, scene, which):
    path = request.getfixturevalue(which)
    assert is_rosbag(path) and is_rgbd(path)
    bag = open_rgbd(path)
    assert bag.frame_count == FRAMES and (bag.width, bag.height) == (scene.width, scene.height)
    assert abs(bag.fps - 30) < 0.1
    c = scene.camera
    assert (bag.camera.fx, bag.camera.fy, bag.camera.cx, bag.camera.cy) == (c.fx, c.fy, c.cx, c.cy)
    seen = []
    for index, time, image in bag.frames(fps=15):
        truth_image, truth_depth = frame_at(scene, index)
        assert np.array_equal(image, truth_image)
        assert np.nanmax(np.abs(bag.depth(index) - truth_depth)) <= 5e-4  # millimetre steps at most
        seen.append((index, round(time, 3)))
    assert seen == [(i, round(i / 30, 3)) for i in range(0, FRAMES, 2)]


def test_a_bag_perceives_as_the_tum_folder_of_the_same_frames(tmp_path, scene):
    bag = make_bag(tmp_path / "take", scene, depth_encoding="32FC1")
    tum = make_tum(tmp_path / "rgbd", scene)
    from_bag = perceive(detect_rgbd(read_rosbag(bag), _segmenter(), domain="kitchen"))
    from_tum = perceive(detect_rgbd(open_rgbd(tum), _segmenter(), domain="kitchen"))
    assert [e.frame for e in from_bag.events] == [e.frame for e in from_tum.events]
    assert [[(r.type, r.subject, r.object, r.value, r.source) for r in e.relations] for e in from_bag.events] == \
        [[(r.type, r.subject, r.object, r.value, r.source) for r in e.relations] for e in from_tum.events]
    assert any(r.source == "depth" for e in from_bag.events for r in e.relations)


def test_infer_a_bag_from_the_command_line(capsys, bag1):
    profile = {"cup": {"hsv": [[[0, 240, 200], [5, 255, 240]]], "max": 1},
               "hand": {"hsv": [[[100, 240, 200], [115, 255, 240]]], "max": 1}}
    path = bag1.parent / "profile.json"
    path.write_text(json.dumps(profile))
    code = main(["infer", str(bag1), "--no-hands", "--profile", str(path), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    chain = json.loads(out.out)["chain"]
    assert {r.get("source") for e in chain["events"] for r in e["relations"]} == {"depth"}


@pytest.mark.parametrize(("kwargs", "loc", "fragment"), [
    ({"camera_info": False}, "camera_info", "no sensor_msgs/CameraInfo"),
    ({"depth_encoding": "8UC1"}, "/camera/aligned_depth_to_color/image_raw[0]", "depth encoding '8UC1'"),
    ({"colour_encoding": "yuv422"}, "/camera/color/image_raw[0]", "colour encoding 'yuv422'"),
    ({"offset_ns": 50_000_000}, "/camera/color/image_raw[", "no depth within"),
    ({"depth_size": (160, 120)}, "/camera/aligned_depth_to_color/image_raw[0]", "registered to colour"),
    ({"colour_topic": "/left/depth_like", "depth_topic": "/right/depth"}, "depth_topic", "cannot tell"),
])
def test_bad_bags_are_named(tmp_path, scene, kwargs, loc, fragment):
    bag = make_bag(tmp_path / "take", scene, frames=3, **kwargs)
    with pytest.raises(ChainError) as caught:
        reader = read_rosbag(bag)
        for index, _, _ in reader.frames():
            reader.depth(index)
    assert any(p.loc.startswith(loc) and fragment in p.msg for p in caught.value.problems), caught.value.problems


def test_a_named_topic_the_bag_lacks_and_a_broken_file(tmp_path, bag2, capsys):
    with pytest.raises(ChainError, match="not an image topic"):
        read_rosbag(bag2, depth_topic="/nope")
    broken = tmp_path / "broken.bag"
    broken.write_bytes(b"#ROSBAG V2.0\nthis is not a bag")
    with pytest.raises(ChainError, match="not a readable ROS bag"):
        read_rosbag(broken)
    assert main(["infer", str(broken)]) == 2
    assert "broken.bag" in capsys.readouterr().err
