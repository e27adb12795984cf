"""ROS 2 bags (mcap or sqlite3) through the pure-Python ``rosbags`` library: record and replay.

- :class:`BagRecorder`: the node writes its inputs and outputs (raw CDR from
  ``rclpy.serialization``) from a writer thread with a bounded queue — a slow
  disk drops messages (counted), never blocks a callback.
- :func:`replay`: ``vlaskills replay BAG`` runs a skill (or plain detection) on
  every synchronised frame of a bag, with the node's converters and
  synchroniser, without rclpy.

Types come from rosbags' Jazzy typestore plus vision_msgs and the vlaskills
interfaces read from their .msg files (installed under ``<prefix>/share`` by
``scripts/build_interfaces.sh``, or from the repository's ``interfaces/``).
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..failures import InputError
from ..jsonio import envelope
from ..runtime import Perception
from ..skills.registry import Outcome
from ..timing import Timings
from ..types import Detections
from .inputs import CameraInputs
from .params import InputSettings
from .runner import CameraFrame, SkillRunner

__all__ = ["BagRecorder", "ReplayedFrame", "find_topics", "replay", "typestore"]

log = logging.getLogger("vlaskills.ros")

IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
_INTERFACES = Path(__file__).resolve().parents[2] / "interfaces"
_EXTRA_PACKAGES = ("vision_msgs", "vlaskills_interfaces")


def _msg_dirs(package: str) -> list[Path]:
    return [Path(sys.prefix) / "share" / package / "msg", _INTERFACES / package / "msg"]


def typestore() -> Any:
    """rosbags' ROS 2 Jazzy typestore with vision_msgs and vlaskills_interfaces messages."""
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


def msgtype_of(msg: Any) -> str:
    """'sensor_msgs/msg/Image' for an rclpy message instance."""
    cls = type(msg)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


class BagRecorder:
    """Writes (topic, rclpy message) pairs to a bag from its own thread."""

    def __init__(self, path: str | Path, storage: str = "mcap", max_queue: int = 64) -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.path = Path(path)
        if self.path.exists():
            raise InputError(f"record.path {self.path} exists; choose a new bag name")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self._typestore = typestore()
        self._queue: queue.Queue[tuple[str, Any, int] | None] = queue.Queue(max_queue)
        self._connections: dict[str, Any] = {}
        self.written = 0
        self.dropped = 0
        self._writer.open()
        self._thread = threading.Thread(target=self._run, name="vlaskills-recorder", daemon=True)
        self._thread.start()

    def write(self, topic: str, msg: Any) -> None:
        """Queue ``msg`` (receive time: now); drops it when the writer is behind."""
        try:
            self._queue.put_nowait((topic, msg, time.time_ns()))
        except queue.Full:
            self.dropped += 1

    def _run(self) -> None:
        from rclpy.serialization import serialize_message

        while (item := self._queue.get()) is not None:
            topic, msg, stamp = item
            try:
                connection = self._connections.get(topic)
                if connection is None:
                    connection = self._writer.add_connection(
                        topic, msgtype_of(msg), typestore=self._typestore
                    )
                    self._connections[topic] = connection
                self._writer.write(connection, stamp, serialize_message(msg))
                self.written += 1
            except (KeyError, ValueError, OSError) as exc:  # an unknown type, a full disk
                self.dropped += 1
                log.error("cannot record %s to %s: %s", topic, self.path, exc)

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(30)
        self._writer.close()


def find_topics(connections: Mapping[str, str]) -> tuple[str, str, str]:
    """(colour, depth, camera_info) topics from {topic: msgtype}: depth is the Image topic
    whose name says "depth"; CameraInfo prefers the colour image's namespace."""
    images = sorted(t for t, kind in connections.items() if kind == IMAGE)
    depth = next((t for t in images if "depth" in t.lower()), "")
    colours = [t for t in images if t != depth and "debug" not in t.lower()]
    if not colours:
        raise InputError(
            f"no colour sensor_msgs/msg/Image topic in the bag; topics: {sorted(connections)}",
            hints=("pass --color-topic",),
        )
    colour = colours[0]
    infos = sorted(t for t, kind in connections.items() if kind == CAMERA_INFO)
    namespace = colour.rsplit("/", 1)[0]
    info = next((t for t in infos if t.startswith(namespace)), infos[0] if infos else "")
    return colour, depth, info


@dataclass(frozen=True)
class ReplayedFrame:
    """One synchronised frame of a bag and what the skill made of it."""

    index: int
    camera: CameraFrame
    outcome: Outcome | Detections
    timings: Timings


def frame_json(item: ReplayedFrame, skill: str | None) -> dict[str, Any]:
    """One replayed frame as JSON: index, stamp (s), frame_id, then the skill's envelope
    (``ok``, ``skill``, ``result`` | ``failure``, ``timing_ms``) or, without a skill,
    ``detections`` ([{bbox, score, label}])."""
    head: dict[str, Any] = {
        "index": item.index,
        "stamp": item.camera.stamp_ns * 1e-9,
        "frame_id": item.camera.frame_id,
    }
    outcome = item.outcome
    if isinstance(outcome, Detections):
        seen = [
            {
                "bbox": [round(float(v), 1) for v in outcome.xyxy[i]],
                "score": round(float(outcome.scores[i]), 3),
                "label": outcome.labels[i],
            }
            for i in range(len(outcome))
        ]
        return {**head, "ok": True, "detections": seen, "timing_ms": item.timings.rounded()}
    return {**head, **envelope(skill or "detect", outcome, item.timings.rounded())}


class _Logger:
    def warning(self, message: str) -> None:
        log.warning(message)


def replay(
    bag: str | Path,
    perception: Perception,
    skill: str | None,
    args: Mapping[str, Any],
    *,
    color_topic: str = "",
    depth_topic: str | None = None,
    camera_info_topic: str | None = None,
    depth_scale: float = 0.001,
    slop: float = 0.02,
    every: int = 1,
    max_frames: int = 0,
) -> Iterator[ReplayedFrame]:
    """Run ``skill`` (None: plain detection) on every ``every``-th synchronised frame.

    Topics default to those :func:`find_topics` picks; ``depth_topic=""`` ignores
    depth. Raises InputError for an unreadable bag or one without a colour topic.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError

    path = Path(bag)
    if not path.exists():
        raise InputError(f"bag {path} does not exist")
    try:
        reader = AnyReader([path], default_typestore=typestore())
        reader.open()
    except (AnyReaderError, OSError) as exc:
        raise InputError(
            f"cannot read bag {path}: {exc}",
            hints=("pass a rosbag2 directory (with metadata.yaml) or an .mcap/.db3 file",),
        ) from exc
    try:
        kinds = {c.topic: c.msgtype for c in reader.connections}
        colour, depth, info = find_topics(kinds)
        settings = InputSettings(
            color_topic or colour,
            depth if depth_topic is None else depth_topic,
            info if camera_info_topic is None else camera_info_topic,
            depth_scale,
            slop,
        )
        inputs = CameraInputs(settings, _Logger())
        handlers = {
            settings.color_topic: inputs.on_color,
            settings.depth_topic: inputs.on_depth,
            settings.camera_info_topic: inputs.on_info,
        }
        wanted = [c for c in reader.connections if c.topic in handlers and c.topic]
        runner = SkillRunner(perception.config, perception)
        seen, index = 0, 0
        for connection, _, raw in reader.messages(connections=wanted):
            before = inputs.slot.seq
            handlers[connection.topic](reader.deserialize(raw, connection.msgtype))
            if inputs.slot.seq == before:
                continue
            seen += 1
            if (seen - 1) % max(every, 1):
                continue
            entry = inputs.slot.latest()
            assert entry is not None
            timings = Timings()
            outcome: Outcome | Detections
            if skill is None:
                with timings.stage("detect"):
                    outcome = runner.detect(entry.value.frame)
            else:
                outcome = runner.run(skill, entry.value.frame, args, timings=timings)
            yield ReplayedFrame(index, entry.value, outcome, timings)
            index += 1
            if max_frames and index >= max_frames:
                break
        if index == 0:
            problems = "; ".join(inputs.problems) or inputs.describe_missing()
            raise InputError(f"no usable frame in {path} ({problems})")
    finally:
        reader.close()
