"""ROS 2 bags (mcap or sqlite3) as frames: one reader, one pairing policy.

Read with the pure-Python ``rosbags`` package (no ROS install needed). The same
:class:`BagReader` is behind an MCP bag camera
(:class:`vlaskills.sources.bag_camera.BagCamera`, stepping or at the recorded pace)
and ``vlaskills replay`` (:func:`vlaskills.ros.bags.replay`, streaming), so both see
the same frames.

Topics (:func:`find_topics`, each may be named instead): the colour stream is a
``sensor_msgs/msg/Image`` topic, the depth stream the Image topic whose name says
"depth", the CameraInfo the one in the colour image's namespace.

Pairing — the ROS node's policy, :class:`vlaskills.sources.sync.ApproximateSync`:
messages are read in recording order and each colour image is paired with the
depth image whose *header stamp* is nearest, if within ``max_skew`` seconds
(default 0.02 s, the node's ``sync.slop``; a depth image pairs at most once).
With a depth topic a colour image that has no depth within ``max_skew`` makes no
frame (frames are RGB-D; pass ``depth_topic=""`` to read colour only). A frame's
CameraInfo is the latest recorded before its set completed, else the bag's
first (a recording may start a few images before the driver's first CameraInfo).
Pairing reads header stamps only, so stepping (MCP) and streaming (replay) give
the same sets; the images are converted when a frame is made, and one that cannot
be used (encoding, size) makes that frame an :class:`InputError`.

A frame: ``stamp_ns`` the colour image's header stamp; ``frame_id`` the CameraInfo's
header frame (the optical frame, REP-103), else the colour image's; ``source``
``"<name>:<index> (<colour topic>)"``, index the set's place in the bag. Encodings:
those of :mod:`vlaskills.sources.conversions`.
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..failures import FailureCode, InputError
from ..hints import Hint
from ..resources import data_dir
from ..types import CameraIntrinsics, Frame
from .conversions import (
    camera_info_to_intrinsics,
    depth_from_image,
    rgb_from_image,
    stamp_to_nanoseconds,
)
from .directory import DEFAULT_FRAME_ID
from .files import parse_intrinsics
from .sync import ApproximateSync

__all__ = [
    "CAMERA_INFO",
    "DEFAULT_MAX_SKEW",
    "BagReader",
    "BagSet",
    "find_topics",
    "is_bag",
    "typestore",
]

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
DEFAULT_MAX_SKEW = 0.02  # s: the node's sync.slop default (half a 30 fps frame period is 17 ms)
DEFAULT_QUEUE_SIZE = 5  # messages per stream held for pairing: the node's sync.queue_size
_INTERFACES = data_dir("interfaces")
_EXTRA_PACKAGES = ("vision_msgs", "vlaskills_interfaces")


def _msg_dirs(package: str) -> list[Path]:
    return [Path(sys.prefix) / "share" / package / "msg", _INTERFACES / package / "msg"]


def typestore() -> Any:
    """rosbags' ROS 2 Jazzy typestore with vision_msgs and vlaskills_interfaces messages
    (read from their .msg files under ``<prefix>/share`` or the repository's interfaces/)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, Any] = {}
    for package in _EXTRA_PACKAGES:
        folder = next((d for d in _msg_dirs(package) if d.is_dir()), None)
        if folder is None:
            continue
        for path in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
    store.register(types)
    return store


def is_bag(path: Path) -> bool:
    """A ROS 2 bag: an .mcap/.db3 file, or a directory holding metadata.yaml."""
    return path.suffix in (".mcap", ".db3") or (path / "metadata.yaml").exists()


def find_topics(connections: Mapping[str, str]) -> tuple[str, str, str]:
    """(colour, depth, camera_info) topics from {topic: msgtype}: depth is the Image topic
    whose name says "depth" ("" if none); CameraInfo prefers the colour image's namespace."""
    images = sorted(t for t, kind in connections.items() if kind == IMAGE)
    depth = next((t for t in images if "depth" in t.lower()), "")
    colours = [t for t in images if t != depth and "debug" not in t.lower()]
    if not colours:
        raise InputError(
            f"no colour {IMAGE} topic in the bag; topics: {sorted(connections)}",
            hints=(Hint.fix_input("pass --color-topic", "color_topic"),),
        )
    colour = colours[0]
    infos = sorted(t for t, kind in connections.items() if kind == CAMERA_INFO)
    namespace = colour.rsplit("/", 1)[0]
    info = next((t for t in infos if t.startswith(namespace)), infos[0] if infos else "")
    return colour, depth, info


@dataclass(frozen=True)
class BagSet:
    """One synchronised set of a bag, by the messages' recording (log) times in ns.

    index: its place among the bag's sets. stamp_ns: the colour image's header stamp.
    depth / info: None without a depth topic / before any CameraInfo.
    """

    index: int
    colour: int
    stamp_ns: int
    depth: int | None
    info: int | None


class BagReader:
    """A bag's colour (+ depth, + CameraInfo) topics as synchronised Frames.

    ``frames()`` streams them in recording order; ``sets()`` lists them (log times
    only, nothing kept) and ``frame(i)`` makes the i-th. ``intrinsics``
    (``"fx,fy,cx,cy"``) replaces the bag's CameraInfo. Raises InputError for a
    missing or unreadable bag, or one without a colour topic. Not thread-safe.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        name: str = "bag",
        color_topic: str = "",
        depth_topic: str | None = None,
        camera_info_topic: str | None = None,
        depth_scale: float = 0.001,
        max_skew: float = DEFAULT_MAX_SKEW,
        queue_size: int = DEFAULT_QUEUE_SIZE,
        intrinsics: str | None = None,
    ) -> None:
        try:
            from rosbags.highlevel import AnyReader, AnyReaderError
        except ImportError as exc:
            raise InputError(
                "reading a bag needs the rosbags package",
                hints=(Hint.fix_setup("pip install rosbags", "install the rosbags package"),),
            ) from exc
        if not name or ":" in name:
            raise InputError(f"bag camera name {name!r}: expected a name without ':'")
        if not max_skew >= 0:
            raise InputError(f"max_skew: expected seconds >= 0, got {max_skew}")
        self.path, self.name = Path(path), name
        self.depth_scale, self.max_skew, self.queue_size = depth_scale, max_skew, queue_size
        self.intrinsics_text = intrinsics
        if not self.path.exists():
            raise InputError(f"bag {self.path} does not exist")
        # a bag is its directory (metadata.yaml); an .mcap/.db3 inside it names it too
        folder = self.path.parent if self.path.suffix in (".mcap", ".db3") else self.path
        try:
            self._reader = AnyReader([folder], default_typestore=typestore())
            self._reader.open()
        except (AnyReaderError, OSError, ValueError) as exc:
            raise InputError(
                f"cannot read bag {self.path}: {exc}",
                hints=(
                    Hint.fix_input(
                        "pass a rosbag2 directory (with metadata.yaml) or an .mcap/.db3 file",
                        "bag",
                    ),
                ),
            ) from exc
        try:
            kinds = {c.topic: c.msgtype for c in self._reader.connections}
            colour, depth, info = find_topics(kinds)
            self.color_topic = color_topic or colour
            self.depth_topic = depth if depth_topic is None else depth_topic
            self.camera_info_topic = info if camera_info_topic is None else camera_info_topic
            self._connections = {
                topic: next((c for c in self._reader.connections if c.topic == topic), None)
                for topic in (self.color_topic, self.depth_topic, self.camera_info_topic)
                if topic
            }
            if self._connections.get(self.color_topic) is None:
                raise InputError(f"bag {self.path} has no topic {self.color_topic}")
            self._first_info = self._first_info_message()
        except BaseException:
            self._reader.close()
            raise
        self._sets: list[BagSet] | None = None
        self.problems: deque[str] = deque(maxlen=8)  # the latest frames that could not be made

    # --- pairing (header stamps only) ------------------------------------------------
    def _first_info_message(self) -> tuple[int, Any] | None:
        """(log time, message) of the bag's first CameraInfo, or None."""
        connection = self._connections.get(self.camera_info_topic)
        if connection is None:
            return None
        for conn, t, raw in self._reader.messages(connections=[connection]):
            return int(t), self._reader.deserialize(raw, conn.msgtype)
        return None

    @property
    def has_camera_info(self) -> bool:
        return self._first_info is not None

    def _paired(self) -> Iterator[tuple[BagSet, dict[str, Any]]]:
        """Each synchronised set with its messages ({"color", "depth"?, "info"?})."""
        streams = ["color", "depth"] if self._connections.get(self.depth_topic) else ["color"]
        sync = ApproximateSync(streams, self.max_skew, self.queue_size)
        stream_of = {self.color_topic: "color", self.depth_topic: "depth"}
        info = self._first_info  # until the first one is read in order: the bag's first
        wanted = [c for c in self._connections.values() if c is not None]
        index = 0

        def made(matched: dict[str, Any]) -> tuple[BagSet, dict[str, Any]]:
            colour_t, colour_msg = matched["color"].value
            depth = matched["depth"].value if "depth" in matched else None
            messages = {"color": colour_msg}
            if depth is not None:
                messages["depth"] = depth[1]
            if info is not None:
                messages["info"] = info[1]
            entry = BagSet(
                index,
                colour_t,
                matched["color"].stamp_ns,
                None if depth is None else depth[0],
                None if info is None else info[0],
            )
            return entry, messages

        for connection, t, raw in self._reader.messages(connections=wanted):
            msg: Any = self._reader.deserialize(raw, connection.msgtype)
            if connection.topic == self.camera_info_topic:
                info = (int(t), msg)
                continue
            stream = stream_of[connection.topic]
            matched = sync.add(stream, stamp_to_nanoseconds(msg.header.stamp), (int(t), msg))
            if matched is not None:
                yield made(matched)
                index += 1
        matched = sync.flush()
        if matched is not None:
            yield made(matched)

    def sets(self) -> list[BagSet]:
        """Every synchronised set of the bag, in order (read once, then cached)."""
        if self._sets is None:
            self._sets = [entry for entry, _ in self._paired()]
        return self._sets

    # --- frames ------------------------------------------------------------------------
    def frames(self) -> Iterator[Frame]:
        """The bag's frames in recording order; a set whose messages cannot be used is
        skipped, its reason kept in ``problems``."""
        for entry, messages in self._paired():
            try:
                yield self._frame(entry, messages)
            except InputError as exc:
                self.problems.append(f"frame {entry.index}: {exc.message}")

    def frame(self, index: int) -> Frame:
        """The frame of set ``index`` (InputError if its messages cannot be used)."""
        entry = self.sets()[index]
        messages = {"color": self._message(self.color_topic, entry.colour)}
        if entry.depth is not None:
            messages["depth"] = self._message(self.depth_topic, entry.depth)
        if entry.info is not None:
            messages["info"] = self._message(self.camera_info_topic, entry.info)
        return self._frame(entry, messages)

    def _message(self, topic: str, t: int) -> Any:
        connection = self._connections[topic]
        assert connection is not None  # sets name only topics the bag has
        for conn, _, raw in self._reader.messages(connections=[connection], start=t, stop=t + 1):
            return self._reader.deserialize(raw, conn.msgtype)
        raise InputError(f"bag {self.path}: no message at {t} ns on {topic}")

    def _frame(self, entry: BagSet, messages: Mapping[str, Any]) -> Frame:
        colour = messages["color"]
        if entry.stamp_ns < 0:  # a Frame's stamp is nanoseconds since the epoch
            raise InputError(f"bag {self.path}: header stamp {entry.stamp_ns} ns is before 1970")
        rgb = rgb_from_image(colour)  # checks encoding, step and size
        h, w = rgb.shape[:2]
        depth = None
        if "depth" in messages:
            depth = depth_from_image(messages["depth"], self.depth_scale)
            if depth.shape != (h, w):
                raise InputError(
                    f"bag {self.path}: depth {depth.shape[1]}x{depth.shape[0]} does not match "
                    f"colour {w}x{h}; register depth to colour",
                    code=FailureCode.DEPTH_INVALID,
                )
        k: CameraIntrinsics | None = None
        frame_id = str(colour.header.frame_id)
        info = messages.get("info")
        if self.intrinsics_text:
            k = parse_intrinsics(self.intrinsics_text, w, h)
        elif info is not None:
            try:
                k = camera_info_to_intrinsics(info)
            except InputError as exc:
                self.problems.append(f"frame {entry.index}: {exc.message}")
            else:
                if (k.width, k.height) != (w, h):
                    self.problems.append(
                        f"frame {entry.index}: CameraInfo is for {k.width}x{k.height} but the "
                        f"image is {w}x{h}"
                    )
                    k = None
                else:
                    frame_id = str(info.header.frame_id) or frame_id
        return Frame(
            rgb=rgb,
            depth=depth,
            intrinsics=k,
            frame_id=frame_id or DEFAULT_FRAME_ID,
            stamp_ns=entry.stamp_ns,
            source=f"{self.name}:{entry.index} ({self.color_topic})",
        )

    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
