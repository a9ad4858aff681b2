"""RGB-D recordings in ROS bags, read without a ROS installation (the ``rosbags`` package).

    with read_rosbag("take.bag") as bag:          # rosbag1 file, or a rosbag2 folder (metadata.yaml)
        for index, time, image in bag.frames(fps=15):   # BGR, as perception.video.Video gives
            depth = bag.depth(index)                     # metres, NaN = no reading

The bag holds a colour stream (``sensor_msgs/Image`` in rgb8 / bgr8 / rgba8 / bgra8 / mono8, or
``sensor_msgs/CompressedImage``), a depth stream registered to it (``sensor_msgs/Image`` 16UC1 /
mono16 in millimetres as REP 118 fixes, or 32FC1 in metres; or image_transport's
``compressedDepth``) and the colour camera's ``sensor_msgs/CameraInfo`` (its K gives fx, fy, cx,
cy). Topics are found by their types and names (a depth topic names "depth"; among several, the
one registered or aligned to colour) or given by name. Frames are paired by header time stamp as
a TUM folder's are (perception.formats.tum.associate: nearest within 0.02 s, each depth once); a
colour frame without depth, a depth image of another size than the colour, an unknown encoding
or a bag that cannot be read is an input error naming the topic and message, never a frame
perceived without depth. The world's ``up`` is not in a bag (it would come from tf): without it
relations are read in the support plane's frame, as for a TUM folder without one.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import cv2
import numpy as np

from kb.errors import ChainError, Problem
from perception.camera import Camera
from perception.formats.tum import MAX_DIFFERENCE, associate, sampled

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
COLOUR_ENCODINGS = {"rgb8": cv2.COLOR_RGB2BGR, "bgr8": None, "rgba8": cv2.COLOR_RGBA2BGR,
                    "bgra8": cv2.COLOR_BGRA2BGR, "mono8": cv2.COLOR_GRAY2BGR}
DEPTH_ENCODINGS = {"16uc1": np.dtype(np.uint16), "mono16": np.dtype(np.uint16), "32fc1": np.dtype(np.float32)}
SUFFIX = ".bag"  # rosbag1; rosbag2 is a folder, uploaded in an archive
COMPRESSED_DEPTH_HEADER = 12  # image_transport's compressedDepth: a 12-byte config, then a 16-bit PNG


def is_rosbag(path: str | Path) -> bool:
    """Whether ``path`` is a rosbag1 file (``.bag``) or a rosbag2 folder (it holds metadata.yaml)."""
    p = Path(path)
    return (p.is_file() and p.suffix.lower() == SUFFIX) or (p.is_dir() and (p / "metadata.yaml").is_file())


def _open(path: Path) -> Any:
    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore
    reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    try:
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:  # rosbags' readers raise their own errors
        raise ChainError([Problem(path.name, f"is not a readable ROS bag: {exc}")]) from exc
    return reader


def _stamp(msg: Any, fallback_ns: int) -> int:
    """Nanoseconds (integers: float seconds since 1970 resolve only ~0.2 us)."""
    stamp = msg.header.stamp
    ns = int(stamp.sec) * 10**9 + int(stamp.nanosec)
    return ns if ns > 0 else fallback_ns  # an unstamped message: the bag's receive time


def _choose(kind: str, topics: list[str], given: str | None, prefer: tuple[str, ...], all_topics: list[str]) -> str:
    if given is not None:
        if given not in topics:
            raise ChainError([Problem(f"{kind}_topic", f"{given!r} is not an image topic of the bag; its image topics: "
                                                       f"{', '.join(all_topics) or '(none)'}")])
        return given
    for word in prefer:
        narrowed = [t for t in topics if word in t.lower()]
        if len(narrowed) == 1:
            return narrowed[0]
        topics = narrowed or topics
    if len(topics) != 1:
        found = ", ".join(topics) if topics else "none"
        raise ChainError([Problem(f"{kind}_topic", f"cannot tell which topic is the {kind} stream (found {found}); "
                                                   f"name it")])
    return topics[0]


def _colour(msg: Any, msgtype: str, where: str) -> np.ndarray:
    if msgtype == COMPRESSED:
        image = cv2.imdecode(np.asarray(msg.data, np.uint8), cv2.IMREAD_COLOR)
        if image is None:
            raise ChainError([Problem(where, f"compressed image ({msg.format}) cannot be decoded")])
        return image
    encoding = msg.encoding.lower()
    if encoding not in COLOUR_ENCODINGS:
        raise ChainError([Problem(where, f"colour encoding {msg.encoding!r} is not supported; supported: "
                                         f"{', '.join(COLOUR_ENCODINGS)}")])
    channels = 1 if encoding == "mono8" else 4 if encoding.endswith("a8") else 3
    image = _rows(msg, np.dtype(np.uint8), channels, where)
    code = COLOUR_ENCODINGS[encoding]
    return np.ascontiguousarray(image) if code is None else cv2.cvtColor(image, code)


def _rows(msg: Any, dtype: np.dtype, channels: int, where: str) -> np.ndarray:
    """A raw sensor_msgs/Image's pixels, (height, width[, channels]), honouring step and byte order."""
    row = msg.width * channels * dtype.itemsize
    data = np.asarray(msg.data, np.uint8)
    if msg.step < row or data.size < msg.step * msg.height:
        raise ChainError([Problem(where, f"holds {data.size} bytes for a {msg.width}x{msg.height} {msg.encoding} image "
                                         f"with step {msg.step}")])
    rows = data[: msg.step * msg.height].reshape(msg.height, msg.step)[:, :row]
    typed = np.ascontiguousarray(rows).view(dtype.newbyteorder(">" if msg.is_bigendian else "<"))
    return typed.reshape((msg.height, msg.width) + ((channels,) if channels > 1 else ())).astype(dtype)


def _depth(msg: Any, msgtype: str, where: str) -> np.ndarray:
    """Metres, NaN where there is no reading."""
    if msgtype == COMPRESSED:
        if "compresseddepth" not in msg.format.lower():
            raise ChainError([Problem(where, f"a depth topic must be raw or compressedDepth, got format "
                                             f"{msg.format!r}")])
        raw = cv2.imdecode(np.asarray(msg.data, np.uint8)[COMPRESSED_DEPTH_HEADER:], cv2.IMREAD_UNCHANGED)
        if raw is None or raw.dtype != np.uint16:
            raise ChainError([Problem(where, "compressedDepth image is not a 16-bit PNG")])
        metres = raw.astype(np.float32) / np.float32(1000)
    else:
        encoding = msg.encoding.lower()
        if encoding not in DEPTH_ENCODINGS:
            raise ChainError([Problem(where, f"depth encoding {msg.encoding!r} is not supported; supported: 16UC1, "
                                             "mono16 (millimetres), 32FC1 (metres)")])
        raw = _rows(msg, DEPTH_ENCODINGS[encoding], 1, where)
        metres = raw.astype(np.float32) / np.float32(1000 if raw.dtype == np.uint16 else 1)
    metres[~(np.isfinite(metres) & (metres > 0))] = np.nan
    return metres


def _camera(reader: Any, infos: list[Any], colour: str, depth: str, width: int, height: int) -> Camera:
    """The CameraInfo beside the depth topic (depth registered to colour carries colour's K), else
    beside the colour topic, else the only one."""
    if not infos:
        raise ChainError([Problem("camera_info", "the bag has no sensor_msgs/CameraInfo topic: the intrinsics "
                                                 "(fx, fy, cx, cy) are needed to read depth in metres")])
    by_topic = {c.topic: c for c in infos}
    chosen = next((by_topic[t] for t in (f"{s.rsplit('/', 1)[0]}/camera_info" for s in (depth, colour))
                   if t in by_topic), infos[0] if len(infos) == 1 else None)
    if chosen is None:
        raise ChainError([Problem("camera_info", f"cannot tell which CameraInfo belongs to {colour} (found "
                                                 f"{', '.join(by_topic)})")])
    for connection, _, raw in reader.messages(connections=[chosen]):
        msg = reader.deserialize(raw, connection.msgtype)
        k = np.asarray(getattr(msg, "k", getattr(msg, "K", ())), np.float64)
        where = f"{chosen.topic}.k"
        if k.shape != (9,) or not (k[0] > 0 and k[4] > 0):
            raise ChainError([Problem(where, f"K must give positive fx and fy, got {k.tolist()}")])
        if (msg.width, msg.height) not in ((width, height), (0, 0)):
            raise ChainError([Problem(f"{chosen.topic}", f"is for {msg.width}x{msg.height} images, the colour is "
                                                         f"{width}x{height}")])
        return Camera(float(k[0]), float(k[4]), float(k[2]), float(k[5]))
    raise ChainError([Problem(chosen.topic, "holds no message")])


@dataclass
class RosBag:
    """A ROS bag's colour frames, each paired with its depth (module doc); ``frames`` reads the bag
    once per iteration and keeps only the depth images of frames not yet yielded."""
    root: Path
    times: np.ndarray           # (N,) seconds from the first colour frame
    camera: Camera
    width: int
    height: int
    fps: float
    colour_topic: str
    depth_topic: str
    match: np.ndarray           # (N,) the depth message paired with each colour message
    _depths: dict[int, np.ndarray] = field(default_factory=dict, repr=False)

    def __enter__(self) -> RosBag:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._depths.clear()

    @property
    def frame_count(self) -> int:
        return len(self.times)

    def frames(self, stride: int | None = None, fps: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
        """(index, seconds, BGR image) of the sampled frames (``stride`` or ``fps``, as Video.frames)."""
        wanted = sampled(self.times, self.fps, stride, fps)
        chosen = set(wanted)
        depth_of = {int(self.match[i]): i for i in wanted}
        images: dict[int, np.ndarray] = {}
        pending = iter(wanted)
        nxt = next(pending, None)
        reader = _open(self.root)
        try:
            counts = {self.colour_topic: 0, self.depth_topic: 0}
            connections = [c for c in reader.connections if c.topic in counts]
            for connection, _, raw in reader.messages(connections=connections):
                n = counts[connection.topic]
                counts[connection.topic] += 1
                is_colour = connection.topic == self.colour_topic
                if (n not in chosen) if is_colour else (n not in depth_of):
                    continue
                msg = reader.deserialize(raw, connection.msgtype)
                where = f"{connection.topic}[{n}]"
                if is_colour:
                    images[n] = self._sized(_colour(msg, connection.msgtype, where), where)
                else:
                    self._depths[depth_of[n]] = self._sized(_depth(msg, connection.msgtype, where), where)
                while nxt is not None and nxt in images and nxt in self._depths:
                    yield nxt, float(self.times[nxt]), images.pop(nxt)
                    nxt = next(pending, None)
        finally:
            reader.close()

    def depth(self, index: int) -> np.ndarray:
        """Frame ``index``'s depth in metres (NaN: no reading), once ``frames`` has yielded it."""
        if index not in self._depths:
            raise ChainError([Problem(f"frame {index}.depth", "read only while frames() yields that frame")])
        return self._depths.pop(index)

    def _sized(self, image: np.ndarray, where: str) -> np.ndarray:
        if image.shape[:2] != (self.height, self.width):
            raise ChainError([Problem(where, f"is {image.shape[1]}x{image.shape[0]}, the colour stream is "
                                             f"{self.width}x{self.height}: depth must be registered to colour "
                                             "(e.g. aligned_depth_to_color)")])
        return image


def read_rosbag(path: str | Path, colour_topic: str | None = None, depth_topic: str | None = None,
                max_difference: float = MAX_DIFFERENCE) -> RosBag:
    """The ROS bag at ``path``, its streams found, its camera read and its frames paired (module doc)."""
    root = Path(path)
    reader = _open(root)
    try:
        images = [c for c in reader.connections if c.msgtype in (IMAGE, COMPRESSED)]
        names = sorted({c.topic for c in images})
        depths = [t for t in names if "depth" in t.lower()]
        depth = _choose("depth", depths, depth_topic, ("aligned", "registered", "image_raw"), names)
        colour = _choose("colour", [t for t in names if t != depth and t not in depths], colour_topic,
                         ("color", "rgb", "image_raw"), names)
        stamps: dict[str, list[int]] = {colour: [], depth: []}
        size = None
        for connection, ns, raw in reader.messages(connections=[c for c in images if c.topic in stamps]):
            msg = reader.deserialize(raw, connection.msgtype)
            stamps[connection.topic].append(_stamp(msg, ns))
            if size is None and connection.topic == colour:
                where = f"{colour}[0]"
                size = _colour(msg, connection.msgtype, where).shape[1::-1]
        if size is None:
            raise ChainError([Problem(colour, "holds no message")])
        camera = _camera(reader, [c for c in reader.connections if c.msgtype == CAMERA_INFO], colour, depth, *size)
    finally:
        reader.close()
    ns = np.array(stamps[colour], np.int64)
    times = (ns - ns[0]) * 1e-9
    if not stamps[depth]:
        raise ChainError([Problem(depth, "holds no message")])
    if np.any(np.diff(times) <= 0):
        bad = int(np.argmax(np.diff(times) <= 0)) + 1
        raise ChainError([Problem(f"{colour}[{bad}]", "header time stamps must increase")])
    match = associate(times, (np.array(stamps[depth], np.int64) - ns[0]) * 1e-9, max_difference)
    missing = np.flatnonzero(match < 0)
    if missing.size:
        raise ChainError([Problem(f"{colour}[{i}]", f"frame at {ns[i] * 1e-9:.6f} s has no depth within "
                                                    f"{max_difference} s on {depth}") for i in missing[:10]])
    fps = float(1.0 / np.median(np.diff(times))) if len(times) > 1 else 30.0
    return RosBag(root, times, camera, int(size[0]), int(size[1]), fps, colour, depth, match)
