"""ROS 2 bags (mcap or sqlite3) through the pure-Python ``rosbags`` library: record and replay.

- :class:`BagRecorder`: the node writes its inputs and outputs (raw CDR from
  ``rclpy.serialization``) from a writer thread with a bounded queue — a slow
  disk drops messages (counted), never blocks a callback.
- :func:`replay`: ``vlaskills replay BAG`` runs a skill (or plain detection) on
  every synchronised frame of a bag, without rclpy. The frames come from
  :class:`vlaskills.sources.bags.BagReader`, the reader MCP bag cameras use too,
  with its one pairing policy (colour with the nearest depth by header stamp
  within ``slop``, the node's :class:`~vlaskills.sources.sync.ApproximateSync`).

Types come from :func:`vlaskills.sources.bags.typestore`: rosbags' Jazzy typestore
plus vision_msgs and the vlaskills interfaces read from their .msg files.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..failures import InputError
from ..jsonio import envelope
from ..perception.tracking import Tracker
from ..runtime import Perception
from ..skills.registry import Outcome
from ..sources.bags import BagReader, find_topics, typestore
from ..timing import RunContext
from ..types import Detections, Frame
from .instances import instances_of, tracked
from .runner import SkillRunner

__all__ = ["BagRecorder", "ReplayedFrame", "find_topics", "replay", "typestore"]

log = logging.getLogger("vlaskills.ros")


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


@dataclass(frozen=True)
class ReplayedFrame:
    """One synchronised frame of a bag and what the skill made of it.

    index: the replayed frames' count (``every`` skips frames); the frame's ``source``
    names its place in the bag. track_ids: with plain detection, each detection's
    track id over the replay (the node's continuous-mode tracker, one per bag).
    """

    index: int
    frame: Frame
    outcome: Outcome | Detections
    timings: RunContext
    track_ids: tuple[int, ...] = ()


def frame_json(item: ReplayedFrame, skill: str | None) -> dict[str, Any]:
    """One replayed frame as JSON: index, stamp (s), stamp_ns, source, frame_id, then the
    skill's envelope (``ok``, ``skill``, ``result`` | ``failure``, ``timing_ms``) or,
    without a skill, ``detections`` ([{bbox, score, label, track_id}])."""
    head: dict[str, Any] = {
        "index": item.index,
        "stamp": item.frame.stamp,
        "stamp_ns": item.frame.stamp_ns,
        "source": item.frame.source,
        "frame_id": item.frame.frame_id,
    }
    outcome = item.outcome
    if isinstance(outcome, Detections):
        seen = [
            {
                "bbox": [round(float(v), 1) for v in outcome.xyxy[i]],
                "score": round(float(outcome.scores[i]), 3),
                "label": outcome.labels[i],
                **({"track_id": item.track_ids[i]} if item.track_ids else {}),
            }
            for i in range(len(outcome))
        ]
        return {**head, "ok": True, "detections": seen, "timing_ms": item.timings.rounded()}
    return {**head, **envelope(skill or "detect", outcome, item.timings.rounded())}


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
    depth; ``slop`` is the reader's max skew (s). Raises InputError for an unreadable
    bag, one without a colour topic, or one without a usable frame.
    """
    with BagReader(
        bag,
        color_topic=color_topic,
        depth_topic=depth_topic,
        camera_info_topic=camera_info_topic,
        depth_scale=depth_scale,
        max_skew=slop,
    ) as reader:
        runner = SkillRunner(perception.config, perception)
        tracker = Tracker()  # plain detection: ids across the bag's frames
        seen, index = 0, 0
        for frame in reader.frames():
            seen += 1
            if (seen - 1) % max(every, 1):
                continue
            timings = RunContext()
            outcome: Outcome | Detections
            track_ids: tuple[int, ...] = ()
            if skill is None:
                with timings.stage("detect"):
                    outcome = runner.detect(frame)
                if isinstance(outcome, Detections):
                    found = instances_of(frame, outcome, perception.config.pose)
                    track_ids = tuple(f.track_id for f in tracked(tracker, frame, found))
            else:
                outcome = runner.run(skill, frame, args, context=timings)
            yield ReplayedFrame(index, frame, outcome, timings, track_ids)
            index += 1
            if max_frames and index >= max_frames:
                break
        for problem in reader.problems:
            log.warning("%s: %s", reader.path, problem)
        if index == 0:
            paired = f" with a {reader.depth_topic} image within {slop:g} s"
            problems = "; ".join(reader.problems) or (
                f"no {reader.color_topic} image" + (paired if reader.depth_topic else "")
            )
            raise InputError(f"no usable frame in {reader.path} ({problems})")
