"""/tf and /tf_static into the node's TF buffer (tf2 is not on PyPI).

Each ``tf2_msgs/TFMessage`` holds ``geometry_msgs/TransformStamped``: the pose
of ``child_frame_id`` in ``header.frame_id`` at ``header.stamp``. Messages on
/tf_static become static edges (valid at every stamp), those on /tf stamped
samples of a bounded history (:class:`vlaskills.perception.tf_buffer.TfBuffer`).
One buffer serves every camera of the node; skills look a camera's transform up
at each image's stamp. QoS as tf2_ros: /tf reliable, volatile, keep last 100;
/tf_static reliable, transient local (late joiners get the latched transforms).

A transform that is not usable (no frame names, a rotation that is not a unit
quaternion, one closing a cycle) is counted, logged (throttled) and reported on
/diagnostics; the rest of its message is kept. Only ``subscribe`` needs rclpy:
tests feed the callbacks (or :func:`add_message`) directly, with rclpy or
rosbags messages alike.
"""

from __future__ import annotations

import time
from typing import Any

from ..perception.tf_buffer import TfBuffer
from ..sources.conversions import stamp_to_nanoseconds
from .inputs import Recorder, StreamStats

__all__ = ["TfListener", "add_message", "tf_qos", "tf_static_qos"]

TF_TOPIC, TF_STATIC_TOPIC = "/tf", "/tf_static"


def tf_qos() -> Any:
    """/tf as tf2_ros listens to it: reliable, volatile, keep last 100."""
    return _reliable_qos(transient_local=False)


def tf_static_qos() -> Any:
    """/tf_static as tf2 publishes it: reliable, transient local (late joiners get it)."""
    return _reliable_qos(transient_local=True)


def _reliable_qos(transient_local: bool) -> Any:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    durability = DurabilityPolicy.TRANSIENT_LOCAL if transient_local else DurabilityPolicy.VOLATILE
    return QoSProfile(
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
    )


def add_message(buffer: TfBuffer, msg: Any, static: bool) -> tuple[int, list[str]]:
    """Store a TFMessage's transforms; returns (how many were stored, the problems)."""
    stored, problems = 0, []
    for t in msg.transforms:
        tr, r = t.transform.translation, t.transform.rotation
        try:
            buffer.set_transform(
                str(t.header.frame_id),
                str(t.child_frame_id),
                (tr.x, tr.y, tr.z),
                (r.x, r.y, r.z, r.w),
                stamp_to_nanoseconds(t.header.stamp),
                static=static,
            )
        except ValueError as exc:
            problems.append(str(exc))
            continue
        stored += 1
    return stored, problems


class TfListener:
    """The node's /tf and /tf_static subscriptions feeding one TfBuffer."""

    def __init__(self, buffer: TfBuffer, logger: Any, record: Recorder | None = None) -> None:
        self.buffer = buffer
        self.logger = logger
        self.record = record
        self.stats = {"tf": StreamStats(TF_TOPIC), "tf_static": StreamStats(TF_STATIC_TOPIC)}
        self._node: Any = None
        self._subscriptions: list[Any] = []
        self._last_log = 0.0

    def subscribe(self, node: Any, callback_group: Any = None) -> None:
        """Subscribe ``node`` to /tf and /tf_static (names resolved with its remaps), the
        callbacks in ``callback_group`` (default: a mutually exclusive group of their own,
        so a /tf flood never waits behind a colour image's conversion)."""
        from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
        from tf2_msgs.msg import TFMessage  # built by scripts/build_interfaces.sh

        self.unsubscribe()
        group = callback_group or MutuallyExclusiveCallbackGroup()
        self._node = node
        for stream, topic, callback, qos in (
            ("tf", TF_TOPIC, self.on_tf, tf_qos()),
            ("tf_static", TF_STATIC_TOPIC, self.on_tf_static, tf_static_qos()),
        ):
            sub = node.create_subscription(TFMessage, topic, callback, qos, callback_group=group)
            self._subscriptions.append(sub)
            self.stats[stream].topic = sub.topic_name

    def unsubscribe(self) -> None:
        if self._node is not None:
            for sub in self._subscriptions:
                self._node.destroy_subscription(sub)
        self._node, self._subscriptions = None, []

    def on_tf(self, msg: Any) -> None:
        self._on("tf", msg, static=False)

    def on_tf_static(self, msg: Any) -> None:
        self._on("tf_static", msg, static=True)

    def _on(self, stream: str, msg: Any, static: bool) -> None:
        stats = self.stats[stream]
        now = time.monotonic()
        stats.received += 1
        stats.last_received = now
        if self.record is not None:
            self.record(stats.topic, msg)
        stored, problems = add_message(self.buffer, msg, static)
        if stored:
            stats.last_accepted = now
        if problems:
            stats.rejected += len(problems)
            stats.last_problem = problems[-1]
            stats.last_rejected = now
            if now - self._last_log > 2.0:  # throttled: a bad publisher must not flood logs
                self._last_log = now
                self.logger.warning(f"rejected transforms on {stats.topic}: {problems[-1]}")

    def status(self) -> dict[str, Any]:
        """JSON-ready: the two streams' counters and the buffer's edges."""
        now = time.monotonic()
        return {
            "streams": {name: s.as_dict(now) for name, s in self.stats.items()},
            "edges": self.buffer.status(),
            "history_s": self.buffer.history_s,
        }
