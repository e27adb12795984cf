"""Camera inputs: sensor-data subscriptions → synchronised frames, latest only.

Callbacks only convert and validate (a copy of ~1 MB per colour image) and
hand the result to the synchroniser; no inference runs here. A message that
cannot be used — wrong step or size, unsupported encoding, depth of another
size than the colour image, CameraInfo with a zero focal length — is counted,
logged (throttled) and reported on /diagnostics and in STALE_INPUT /
NO_CAMERA_INFO failures; the node carries on.

Pairing: colour with depth by header stamp within ``sync.slop``
(:class:`vlaskills.sources.sync.ApproximateSync`, the policy bags are read with);
CameraInfo is
the latest valid one for the image's size (drivers publish it with every
image; it rarely changes). The frame's ``frame_id`` is CameraInfo's header
frame (the camera optical frame, REP-103), else the colour image's.

With a depth topic, every valid colour image is also kept on its own, without
depth (``color_slot``): skills that need no depth (find_object, verify_object,
ground_query) are served from it when depth stops or no longer pairs, instead of
being refused with STALE_INPUT for an input they do not use.

Depth that is not on the colour pixels (another resolution, its own sensor):
with ``depth_camera_info_topic`` set, depth keeps its own CameraInfo (size and
frame: the CameraInfo's frame_id, else the depth image's) and a paired frame's
depth is registered into the colour image by
:func:`vlaskills.sources.registration.register_depth`, with the depth → colour
transform looked up in the node's TF buffer (/tf_static, or /tf at the image's
stamp) — before any skill sees it. That costs ~30-50 ms per frame (320x240 depth
onto 640x480 here), paid by the reader (a goal's frame wait, continuous mode) when
it first takes the frame, once per frame (:mod:`vlaskills.ros.frame_slot`): the
callbacks keep the raw depth and the depth CameraInfo it paired with, so frames
nobody reads cost nothing and the callbacks are not held up. A depth frame that
cannot be registered (no depth CameraInfo of its size, no colour CameraInfo: when it
pairs; no transform: when it is read) is rejected like any unusable message; the
colour image alone still serves the skills that need no depth.

Only ``subscribe`` needs rclpy (tests feed the callbacks directly).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..failures import InputError, VlaskillsError
from ..sources.conversions import (
    camera_info_to_intrinsics,
    depth_from_image,
    rgb_from_image,
    stamp_to_nanoseconds,
)
from ..sources.registration import register_depth
from ..sources.sync import ApproximateSync, Stamped
from ..types import CameraIntrinsics, Frame
from .frame_slot import FrameSlot, PendingFrame, RawDepth
from .params import InputSettings
from .sync import LatestSlot

__all__ = ["CameraInputs", "StreamStats", "sensor_qos"]

Recorder = Callable[[str, Any], None]  # (topic, message): e.g. BagRecorder.write
# what depth registration looks the depth → colour transform up in: a TfBuffer's
# lookup(target, source, stamp_ns) (raises TransformUnavailable when it cannot)
Transforms = Any


def sensor_qos(depth: int) -> Any:
    """Sensor data: best effort (matches reliable publishers too), volatile, keep last."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        reliability=ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.VOLATILE,
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
    )


@dataclass
class StreamStats:
    """Counters of one input stream (updated by its callback)."""

    topic: str
    received: int = 0
    rejected: int = 0
    last_problem: str = ""
    last_received: float | None = None  # monotonic seconds
    last_accepted: float | None = None  # the latest message that passed validation
    last_rejected: float | None = None  # the latest message refused (then last_problem)

    def failing(self) -> bool:
        """The stream's latest verdict is a rejection (an old one, since healed, is not)."""
        return self.last_rejected is not None and (
            self.last_accepted is None or self.last_rejected >= self.last_accepted
        )

    def as_dict(self, now: float) -> dict[str, Any]:
        age = None if self.last_received is None else round(now - self.last_received, 3)
        return {
            "topic": self.topic,
            "received": self.received,
            "rejected": self.rejected,
            "last_problem": self.last_problem,
            "seconds_since_last": age,
        }


class CameraInputs:
    """Subscriptions, validation, synchronisation and the latest frame."""

    def __init__(
        self,
        settings: InputSettings,
        logger: Any,
        record: Recorder | None = None,
        transforms: Transforms | None = None,
    ):
        self.settings = settings
        self.logger = logger
        self.record = record
        self.transforms = transforms  # for depth registration (the node's TF buffer)
        streams = ["color", "depth"] if settings.depth_topic else ["color"]
        self.sync = ApproximateSync(streams, settings.slop, settings.queue_size)
        self.slot = FrameSlot(self._register)  # unregistered depth: registered when read
        # the latest colour image alone (depth None), for skills that need no depth
        self.color_slot: LatestSlot[Frame] | None = LatestSlot() if settings.depth_topic else None
        self.stats = {
            "color": StreamStats(settings.color_topic),
            "depth": StreamStats(settings.depth_topic),
            "camera_info": StreamStats(settings.camera_info_topic),
            "depth_camera_info": StreamStats(settings.depth_camera_info_topic),
        }
        self.problems: deque[str] = deque(maxlen=8)  # the latest problems, any stream
        self._info: tuple[CameraIntrinsics, str] | None = None  # latest valid, its frame
        self._depth_info: tuple[CameraIntrinsics, str] | None = None  # of unregistered depth
        self._node: Any = None  # the node subscribed on, while subscribed
        self._subscriptions: list[Any] = []
        self._thread: Any = None  # the GroupThread serving them, if their own
        self._lock = threading.Lock()
        self._last_log = 0.0
        self._reject_lock = threading.Lock()  # readers reject too (a depth not registered)

    # --- subscriptions -----------------------------------------------------------------
    def subscribe(self, node: Any, callback_group: Any = None) -> None:
        """Subscribe on ``node`` itself (the lifecycle node a launch file names): topic
        names resolve in its namespace and its ``--ros-args -r`` remaps apply, and the
        graph (``ros2 node info``) lists the inputs under it.

        The callbacks run one at a time (the synchroniser is not locked), in
        ``callback_group`` when given (served by the node's executor), else in a
        mutually exclusive group of their own served by a thread of their own
        (:class:`~vlaskills.ros.camera_thread.GroupThread`, ``<node>_camera_<camera>``),
        so goals, services and the node's executor never delay a frame. Measured by
        scripts/camera_latency.py (640x480 rgb8 at 30 Hz, stamp → callback, median / p95,
        a 2-core machine shared with other work): at load ~5.5 this thread 8.9-10.3 /
        18-23 ms, the former hidden helper node with an executor of its own 10.9 / 22 ms,
        the same group served by the node's MultiThreadedExecutor 20.5 / 55 ms; at load
        13-17: 12.6-25.5 / 21-76, 16-24 / 32-63 and 56-58 / 88-94 ms.
        """
        from sensor_msgs.msg import CameraInfo, Image

        from .camera_thread import GroupThread, OwnThreadGroup

        s = self.settings
        own = OwnThreadGroup() if callback_group is None else None
        group = callback_group or own
        qos = sensor_qos(s.qos_depth)
        wanted: list[tuple[str, Any, str, Callable[[Any], None], Any]] = [
            ("color", Image, s.color_topic, self.on_color, qos)
        ]
        if s.depth_topic:
            wanted.append(("depth", Image, s.depth_topic, self.on_depth, qos))
        if s.camera_info_topic:
            wanted.append(("camera_info", CameraInfo, s.camera_info_topic, self.on_info, qos))
        if s.depth_topic and s.depth_camera_info_topic:
            topic = s.depth_camera_info_topic
            wanted.append(("depth_camera_info", CameraInfo, topic, self.on_depth_info, qos))
        self.unsubscribe()
        self._node = node
        for stream, msg_type, topic, callback, profile in wanted:
            sub = node.create_subscription(msg_type, topic, callback, profile, callback_group=group)
            self._subscriptions.append(sub)
            self.stats[stream].topic = sub.topic_name  # resolved: namespace and remaps
        if own is not None:
            self._thread = GroupThread(node, own, f"{node.get_name()}_camera_{s.name}")
            self._thread.start()

    def unsubscribe(self) -> None:
        """Stop the camera thread, destroy the subscriptions; forget the latest frame."""
        if self._thread is not None:
            self._thread.stop()
            self._thread = None
        if self._node is not None:
            for sub in self._subscriptions:
                self._node.destroy_subscription(sub)
        self._node = None
        self._subscriptions = []
        self.slot.clear()
        if self.color_slot is not None:
            self.color_slot.clear()

    # --- callbacks (convert and validate only) -----------------------------------------
    def _reject(self, stream: str, problem: str) -> None:
        with self._reject_lock:
            self._count_rejection(stream, problem)

    def _count_rejection(self, stream: str, problem: str) -> None:
        stats = self.stats[stream]
        stats.rejected += 1
        stats.last_problem = problem
        stats.last_rejected = time.monotonic()
        self.problems.append(f"{stream}: {problem}")
        now = time.monotonic()
        if now - self._last_log > 2.0:  # throttled: a flood of bad frames must not flood logs
            self._last_log = now
            self.logger.warning(f"rejected {stream} message on {stats.topic}: {problem}")

    def _received(self, stream: str, topic: str, msg: Any) -> int:
        stats = self.stats[stream]
        stats.received += 1
        stats.last_received = time.monotonic()
        if self.record is not None:
            self.record(topic, msg)
        return stamp_to_nanoseconds(msg.header.stamp) if hasattr(msg, "header") else 0

    def on_color(self, msg: Any) -> None:
        stamp = self._received("color", self.settings.color_topic, msg)
        if stamp < 0:  # a Frame's stamp is nanoseconds since the epoch
            self._reject("color", f"header stamp {stamp} ns is before the epoch")
            return
        try:
            rgb = rgb_from_image(msg)
        except InputError as exc:
            self._reject("color", exc.message)
            return
        self._accepted("color")
        # which image: the n-th colour message this node received on the topic
        image = (rgb, str(msg.header.frame_id), self.stats["color"].received - 1)
        if self.color_slot is not None:
            alone = self._camera_frame(image, None, stamp, report=False)
            if alone is not None:
                self.color_slot.put(alone)
        self._offer("color", stamp, image)

    def on_depth(self, msg: Any) -> None:
        stamp = self._received("depth", self.settings.depth_topic, msg)
        try:
            depth = depth_from_image(msg, self.settings.depth_scale)
        except InputError as exc:
            self._reject("depth", exc.message)
            return
        self._accepted("depth")
        self._offer("depth", stamp, (depth, str(msg.header.frame_id)))

    def on_depth_info(self, msg: Any) -> None:
        self._received("depth_camera_info", self.settings.depth_camera_info_topic, msg)
        try:
            intrinsics = camera_info_to_intrinsics(msg)
        except InputError as exc:
            self._reject("depth_camera_info", exc.message)
            with self._lock:
                self._depth_info = None
            return
        self._accepted("depth_camera_info")
        with self._lock:
            self._depth_info = (intrinsics, str(msg.header.frame_id))

    def on_info(self, msg: Any) -> None:
        self._received("camera_info", self.settings.camera_info_topic, msg)
        try:
            intrinsics = camera_info_to_intrinsics(msg)
        except InputError as exc:
            self._reject("camera_info", exc.message)
            with self._lock:
                self._info = None  # a camera that turned bad is not trusted on old data
            return
        self._accepted("camera_info")
        with self._lock:
            self._info = (intrinsics, str(msg.header.frame_id))

    def _accepted(self, stream: str) -> None:
        self.stats[stream].last_accepted = time.monotonic()

    # --- pairing -------------------------------------------------------------------------
    def _offer(self, stream: str, stamp: int, value: Any) -> None:
        matched = self.sync.add(stream, stamp, value)
        if matched is not None:
            self._emit(matched)

    def _emit(self, matched: dict[str, Stamped]) -> None:
        depth = matched["depth"].value if "depth" in matched else None  # (array, frame_id)
        camera = self._camera_frame(matched["color"].value, depth, matched["color"].stamp_ns)
        if camera is not None:
            self.slot.put(camera)

    def _camera_frame(
        self,
        image: tuple[Any, str, int],
        depth: tuple[Any, str] | None,
        stamp_ns: int,
        report: bool = True,
    ) -> Frame | None:
        """The frame of a colour image ``(rgb, header frame_id, n)`` (with its depth
        ``(array, header frame_id)``, if any: a :class:`PendingFrame`, registered when
        read, when it has its own CameraInfo) and the latest CameraInfo of its size;
        None when the depth does not fit.
        ``report``: count and log what does not fit (once per set: the colour-only frames
        pass False). Its source: ``"ros:<n> (<colour topic>)"``."""
        rgb, image_frame, n = image
        height, width = rgb.shape[:2]
        intrinsics, frame_id = None, image_frame
        with self._lock:
            info = self._info
        if info is not None:
            if (info[0].width, info[0].height) == (width, height):
                intrinsics, frame_id = info[0], info[1] or image_frame
            elif report:
                self._reject(
                    "camera_info",
                    f"CameraInfo is for {info[0].width}x{info[0].height} but the image is "
                    f"{width}x{height}",
                )
        frame_id = self.settings.optical_frame or frame_id or "camera_color_optical_frame"
        source = f"ros:{n} ({self.settings.color_topic})"
        if depth is not None and self.settings.depth_camera_info_topic:
            raw = self._unregistered(depth, intrinsics, frame_id)
            if raw is None:
                return None
            return PendingFrame(
                rgb=rgb,
                intrinsics=intrinsics,
                frame_id=frame_id,
                stamp_ns=stamp_ns,
                source=source,
                raw=raw,
            )
        depth_array = None
        if depth is not None:
            depth_array = depth[0]
            if depth_array.shape != (height, width):
                self._reject(
                    "depth",
                    f"depth is {depth_array.shape[1]}x{depth_array.shape[0]} but the colour "
                    f"image is {width}x{height}; set depth_camera_info_topic to register it",
                )
                return None
        return Frame(
            rgb=rgb,
            depth=depth_array,
            intrinsics=intrinsics,
            frame_id=frame_id,
            stamp_ns=stamp_ns,
            source=source,
        )

    def _unregistered(
        self, depth: tuple[Any, str], colour: CameraIntrinsics | None, colour_frame: str
    ) -> RawDepth | None:
        """Unregistered depth with what registering it needs, or None (rejected: no colour
        or depth CameraInfo that fits, or depth in another frame and no TF buffer).
        Cheap: the callbacks check this much; the reader registers."""
        array, image_frame = depth
        with self._lock:
            info = self._depth_info
        if colour is None:
            self._reject("depth", "no colour CameraInfo of the image's size to register depth to")
            return None
        if info is None:
            self._reject("depth_camera_info", "no valid depth CameraInfo yet: depth not registered")
            return None
        depth_k, depth_frame = info[0], info[1] or image_frame
        if (depth_k.height, depth_k.width) != array.shape:
            self._reject(
                "depth_camera_info",
                f"depth CameraInfo is for {depth_k.width}x{depth_k.height} but the depth image "
                f"is {array.shape[1]}x{array.shape[0]}",
            )
            return None
        if _other_frame(depth_frame, colour_frame) and self.transforms is None:
            self._reject("depth", "depth registration needs TF, and the node has no buffer")
            return None
        return RawDepth(array, depth_k, depth_frame)

    def _register(self, pending: PendingFrame) -> Frame | None:
        """``pending`` with its depth on the colour pixels (HxW float32 metres), or None
        (rejected: no depth → colour transform at the frame's stamp). Run by the frame's
        first reader (:class:`~vlaskills.ros.frame_slot.FrameSlot`), once."""
        raw, colour_frame, transforms = pending.raw, pending.frame_id, self.transforms
        assert raw is not None and pending.intrinsics is not None  # checked when it paired
        extrinsic = None  # the same frame: no transform to look up
        if _other_frame(raw.frame_id, colour_frame) and transforms is not None:
            try:
                lookup = transforms.lookup(colour_frame, raw.frame_id, pending.stamp_ns)
            except VlaskillsError as exc:
                self._reject("depth", f"no transform {raw.frame_id} -> {colour_frame}: {exc}")
                return None
            extrinsic = lookup.matrix
        depth = register_depth(raw.array, raw.intrinsics, pending.intrinsics, extrinsic)
        return Frame(
            rgb=pending.rgb,
            depth=depth,
            intrinsics=pending.intrinsics,
            frame_id=colour_frame,
            stamp_ns=pending.stamp_ns,
            source=pending.source,
        )

    # --- reporting -----------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """JSON-ready input status: per-stream counters, the latest frame's age, problems."""
        now = time.monotonic()
        latest = self.slot.newest_received()  # registers nothing
        streams = {name: stats.as_dict(now) for name, stats in self.stats.items() if stats.topic}
        return {
            "streams": streams,
            "frames_synchronised": self.sync.emitted,
            "frames_overwritten": self.slot.overwritten,
            "buffered_messages": self.sync.buffered(),
            "seconds_since_last_frame": None if latest is None else round(now - latest, 3),
            "problems": list(self.problems),
        }

    def describe_missing(
        self, streams: tuple[str, ...] = ("color", "depth", "camera_info"), max_age: float = 1.0
    ) -> str:
        """Why there is no fresh frame, in a phrase ("depth: nothing received on /d"),
        naming only ``streams`` (those the skill needs) and only what is wrong *now*:
        a stream never received, whose latest message was rejected, or silent for more
        than ``max_age`` seconds. A rejection that later messages healed is not listed."""
        now = time.monotonic()
        parts = []
        if "depth" in streams and "depth_camera_info" not in streams:
            streams = (*streams, "depth_camera_info")  # unregistered depth needs its CameraInfo
        for name in streams:
            stats = self.stats[name]
            if not stats.topic:
                continue
            if stats.received == 0:
                parts.append(f"{name}: nothing received on {stats.topic}")
            elif stats.failing() and stats.last_problem:
                parts.append(f"{name}: {stats.rejected} rejected ({stats.last_problem})")
            elif stats.last_received is not None and now - stats.last_received > max_age:
                parts.append(f"{name}: last message {now - stats.last_received:.1f} s ago")
        if parts:
            return "; ".join(parts)
        if "depth" in streams and self.settings.depth_topic:
            return "inputs arrive but do not pair within sync.slop"
        return "the inputs arrive but no frame was made from them in time"

    def camera_info_problem(self) -> str:
        stats = self.stats["camera_info"]
        if not stats.topic:
            return "no camera_info_topic is configured"
        if stats.received == 0:
            return f"no CameraInfo received on {stats.topic}"
        return stats.last_problem or f"CameraInfo on {stats.topic} does not fit the image"


def _other_frame(depth_frame: str, colour_frame: str) -> bool:
    """Depth in a frame of its own: registering it needs the depth → colour transform."""
    return bool(depth_frame) and depth_frame.lstrip("/") != colour_frame.lstrip("/")
