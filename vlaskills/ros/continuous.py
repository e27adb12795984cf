"""Continuous mode: detect on the newest frame, at most ``continuous.max_rate`` times a second.

A worker thread (never a subscription callback) waits for a frame newer than
the last one it processed, takes the *newest* (frames that arrived meanwhile
are skipped, not queued: no backlog), and publishes:

- ``target_query`` empty: every detection above ``detection.score_threshold``;
- ``target_query`` set: FindObject on it — the target and candidates, the
  target's pose (with depth) and markers.

Both parameters are live: the next frame uses the new values.

Identity: one :class:`~vlaskills.perception.tracking.Tracker` per camera stream
(keyed by the frame's ``frame_id``) gives every published detection its track id
(Detection2D.id, Detection3D.id, the instance-mask pixels; see
:mod:`vlaskills.ros.instances`), with the live ``tracking.*`` parameters. A frame
whose detection failed does not reach the tracker; ``stop()`` (deactivate) forgets
every track, so ids start again at 1 on the next activation. The 3D detections
are given in the base (target) frame at the frame's stamp
(:func:`vlaskills.skills.localize_pose.base_transform`, as poses and grasps are).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from typing import Any

from ..failures import SkillFailure
from ..perception.tracking import Tracker, TrackerParams
from ..perception.transforms import StaticTransform
from ..serving.server import SkillServer
from .instances import Instance, instances_of, target_of, tracked
from .messages import outcome_objects
from .outputs import Outputs
from .params import NodeSettings
from .sync import LatestSlot

__all__ = ["ContinuousDetector"]


class ContinuousDetector:
    """The continuous-mode worker thread; ``start()`` on activate, ``stop()`` on deactivate."""

    def __init__(
        self,
        slot: LatestSlot[Any],
        runner: SkillServer,
        outputs: Outputs,
        settings: Callable[[], NodeSettings],
        logger: Any,
    ) -> None:
        self.slot = slot
        self.runner = runner
        self.outputs = outputs
        self.settings = settings
        self.logger = logger
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.processed = 0
        self.latency_ms: deque[float] = deque(maxlen=100)  # frame arrival → published
        self.run_ms: deque[float] = deque(maxlen=100)  # inference alone
        self.trackers: dict[str, Tracker] = {}  # camera frame_id → its tracker

    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="vlaskills-continuous", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 10.0) -> None:
        self._stop.set()
        self.slot.notify()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                self.logger.error("continuous worker did not stop within its timeout")
        self._thread = None
        self.trackers = {}  # deactivated: the next activation's ids start again at 1

    def _loop(self) -> None:
        last_seq = 0
        next_start = 0.0
        while not self._stop.is_set():
            settings = self.settings()
            if not settings.continuous:
                self._stop.wait(0.1)
                continue
            entry = self.slot.wait_newer(last_seq, 0.25, stop=self._stop.is_set)
            if entry is None:
                continue
            delay = next_start - time.monotonic()
            if delay > 0:  # the rate bound: wait, then take whatever is newest by then
                if self._stop.wait(delay):
                    break
                entry = self.slot.latest() or entry
            last_seq = entry.seq
            start = time.monotonic()
            next_start = start + 1.0 / settings.max_rate
            try:
                self._process(entry.value, settings.target_query.strip(), settings.tracking)
            except Exception:  # a bug in publishing: logged in full; the worker carries on
                if self._stop.is_set():
                    break  # stopping (shutdown): what failed was publishing on the way out
                self.logger.error(f"continuous mode failed on a frame:\n{traceback.format_exc()}")
            done = time.monotonic()
            self.processed += 1
            self.run_ms.append((done - start) * 1000)
            self.latency_ms.append((done - entry.received) * 1000)

    def tracker(self, camera_frame: str, params: TrackerParams) -> Tracker:
        """The tracker of a camera stream (made on its first frame), with ``params``."""
        tracker = self.trackers.get(camera_frame)
        if tracker is None:
            tracker = self.trackers[camera_frame] = Tracker(params)
        tracker.params = params  # live parameters: the next frame associates with them
        return tracker

    def _process(self, camera: Any, query: str, tracking: TrackerParams) -> None:
        pose = self.runner.config.pose
        if query:
            outcome = self.runner.run("find_object", camera, {"query": query})
            instances = instances_of(camera, outcome_objects(outcome), pose)
            tracker = self.tracker(camera.frame_id, tracking)
            found = tracked(tracker, camera, instances)
            self.outputs.publish_outcome(camera, outcome, found, self._target(camera, found))
            return
        detections = self.runner.detect(camera)
        if isinstance(detections, SkillFailure):
            self.logger.warning(f"continuous detection failed: {detections.message}")
            return
        instances = instances_of(camera, detections, pose)
        tracker = self.tracker(camera.frame_id, tracking)
        found = tracked(tracker, camera, instances)
        self.outputs.publish_detections(camera, detections, found, self._target(camera, found))

    def _target(self, camera: Any, found: list[Instance]) -> StaticTransform | None:
        return target_of(self.runner.perception, camera, found, self.logger)

    def status(self) -> dict[str, Any]:
        def median(values: deque[float]) -> float | None:
            ordered = sorted(values)
            return round(ordered[len(ordered) // 2], 2) if ordered else None

        return {
            "processed": self.processed,
            "median_latency_ms": median(self.latency_ms),
            "median_inference_ms": median(self.run_ms),
            "tracks": {name: len(t.tracks) for name, t in list(self.trackers.items())},
        }
