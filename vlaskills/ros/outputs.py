"""The node's outputs: detections, the target's pose, RViz markers, a debug image, diagnostics.

Topics (names are parameters):

- ``/vision/detections`` vision_msgs/Detection2DArray, every processed frame
  (empty when nothing was found), stamped with the colour image's stamp;
  ``Detection2D.id`` is the object's track id ("7"), stable across frames
  (:mod:`vlaskills.perception.tracking`, one tracker per camera stream);
- ``/vision/detections_3d`` vision_msgs/Detection3DArray, every processed frame:
  the detections with a 3D box from their mask's depth points (same ids, labels
  and scores as their Detection2D; the others are left out: their 3D is unknown),
  in the base (target) frame at the image's stamp when one is configured, else —
  or when TF cannot give it — in the camera optical frame; the header says which;
- ``/vision/instance_mask`` sensor_msgs/Image mono16, the colour image's size,
  stamp and frame_id: each detection's mask pixels hold its track id (Detection2D.id
  "7" ↔ pixel value 7), 0 is background; only segmentation masks are drawn (a
  box-as-mask candidate, ``mask_source: box``, has no pixels there); published
  while someone subscribes;
- ``/vision/object_pose`` geometry_msgs/PoseStamped, the target's pose in the
  camera optical frame, when it has one;
- ``/vision/markers`` visualization_msgs/MarkerArray: a box and a label per
  posed object;
- ``/vision/debug_image`` sensor_msgs/Image rgb8, drawn only while someone
  subscribes;
- ``/diagnostics`` diagnostic_msgs/DiagnosticArray: input counters and problems.

Results are published only while the node is active (lifecycle publishers).
Unknown 3D (no fitted pose) is stated, never a silent zero pose: the hypothesis's
``pose.covariance`` is -1 in every entry (:mod:`vlaskills.ros.messages`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from rclpy.qos import QoSProfile

from ..failures import SkillFailure
from ..perception.transforms import StaticTransform
from ..skills.registry import Outcome
from ..skills.results import FindResult, FoundObject
from ..sources.conversions import image_from_array
from ..types import Detections, Frame
from .inputs import sensor_qos
from .instances import Instance
from .messages import (
    detection_3d_array,
    detection_array,
    header,
    instance_mask_image,
    marker_array,
    outcome_objects,
    pose_stamped,
)
from .params import NodeSettings

__all__ = ["Outputs", "draw_boxes"]

_COLOURS = ((0, 255, 0), (255, 200, 0))  # target, others (RGB)


def draw_boxes(rgb: np.ndarray, boxes: Sequence[tuple[Sequence[float], str, float]]) -> np.ndarray:
    """A copy of ``rgb`` with (xyxy pixels, label, score) boxes drawn; the first is green."""
    import cv2

    canvas = rgb.copy()
    for i, (box, label, score) in reversed(list(enumerate(boxes))):
        colour = _COLOURS[0 if i == 0 else 1]
        x1, y1, x2, y2 = (round(v) for v in box)
        cv2.rectangle(canvas, (x1, y1), (x2, y2), colour, 2)
        cv2.putText(
            canvas,
            f"{label} {score:.2f}",
            (x1 + 2, max(y1 - 6, 12)),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.5,
            colour,
            1,
            cv2.LINE_AA,
        )
    return canvas


class Outputs:
    """Publishers of the node; created on configure, destroyed on cleanup."""

    def __init__(self, node: Any, settings: NodeSettings) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped
        from sensor_msgs.msg import Image
        from vision_msgs.msg import Detection2DArray, Detection3DArray
        from visualization_msgs.msg import MarkerArray

        self.node = node
        self.settings = settings
        reliable = QoSProfile(depth=10)
        self.detections = node.create_lifecycle_publisher(
            Detection2DArray, settings.detections_topic, reliable
        )
        self.detections_3d = node.create_lifecycle_publisher(
            Detection3DArray, settings.detections_3d_topic, reliable
        )
        self.instance_mask = node.create_lifecycle_publisher(
            Image, settings.instance_mask_topic, QoSProfile(depth=2)
        )
        self.pose = node.create_lifecycle_publisher(
            PoseStamped, settings.object_pose_topic, reliable
        )
        self.markers = node.create_lifecycle_publisher(
            MarkerArray, settings.markers_topic, reliable
        )
        self.debug_image = node.create_lifecycle_publisher(
            Image, settings.debug_image_topic, sensor_qos(1)
        )
        # diagnostics report while inactive too: a plain publisher
        self.diagnostics = node.create_publisher(DiagnosticArray, "/diagnostics", reliable)
        self.published = 0
        self.record: Callable[[str, Any], None] | None = None  # e.g. BagRecorder.write

    def _publish(self, publisher: Any, msg: Any) -> None:
        publisher.publish(msg)
        if self.record is not None:
            self.record(publisher.topic_name, msg)

    def destroy(self) -> None:
        publishers = (self.detections, self.detections_3d, self.instance_mask, self.pose)
        for pub in (*publishers, self.markers, self.debug_image):
            self.node.destroy_lifecycle_publisher(pub)
        self.node.destroy_publisher(self.diagnostics)

    def _publish_instances(
        self,
        camera: Frame,
        head: Any,
        instances: Sequence[Instance],
        target: StaticTransform | None,
    ) -> None:
        """The 2D and 3D detections (the 3D ones in ``target.parent`` when given) and the
        instance-mask image of one frame."""
        self._publish(self.detections, detection_array(head, instances))
        self._publish(self.detections_3d, detection_3d_array(head, instances, target))
        if self.settings.publish_instance_mask and self.instance_mask.get_subscription_count():
            image = instance_mask_image(head, instances, camera.height, camera.width)
            self._publish(self.instance_mask, image)
        self.published += 1

    def publish_detections(
        self,
        camera: Frame,
        detections: Detections,
        instances: Sequence[Instance],
        target: StaticTransform | None = None,
    ) -> None:
        """Every detection of a frame (continuous mode without a target query);
        ``instances``: the same detections with their track ids, masks and 3D boxes;
        ``target``: the camera in the target frame (3D detections are given there)."""
        head = header(camera.stamp_ns, camera.frame_id)
        self._publish_instances(camera, head, instances, target)
        if self._wants_debug_image():
            boxes = [
                (tuple(detections.xyxy[i]), detections.labels[i], float(detections.scores[i]))
                for i in range(len(detections))
            ]
            self._publish_image(camera, draw_boxes(camera.rgb, boxes))

    def publish_outcome(
        self,
        camera: Frame,
        outcome: Outcome,
        instances: Sequence[Instance],
        target: StaticTransform | None = None,
    ) -> None:
        """A skill's objects (the target first), its pose and markers; nothing found: empty.
        ``instances``: the outcome's objects, in that order, with their track ids."""
        head = header(camera.stamp_ns, camera.frame_id)
        objects: list[FoundObject] = outcome_objects(outcome)
        self._publish_instances(camera, head, instances, target)
        if objects and objects[0].pose is not None:
            self._publish(self.pose, pose_stamped(objects[0].pose, head))
        self.markers.publish(marker_array(head, objects))
        if self._wants_debug_image():
            self._publish_image(camera, self._draw(camera, outcome, objects))

    def _draw(self, camera: Frame, outcome: Outcome, objects: list[FoundObject]) -> Any:
        if isinstance(outcome, FindResult):
            from ..annotate import annotate

            return annotate(camera.rgb, outcome, camera.intrinsics)
        boxes = [(f.bbox, f.label, f.score) for f in objects]
        if isinstance(outcome, SkillFailure):
            boxes = [
                (tuple(c["bbox"]), str(c.get("label", "")), float(c.get("score", 0.0)))
                for c in outcome.evidence.get("candidates", ())
                if isinstance(c, dict) and len(c.get("bbox", ())) == 4
            ]
        return draw_boxes(camera.rgb, boxes)

    def _wants_debug_image(self) -> bool:
        return self.settings.publish_debug_image and self.debug_image.get_subscription_count() > 0

    def _publish_image(self, camera: Frame, rgb: np.ndarray) -> None:
        self.debug_image.publish(
            image_from_array(rgb, "rgb8", header(camera.stamp_ns, camera.frame_id))
        )

    def publish_diagnostics(self, name: str, level: int, message: str, values: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        status = DiagnosticStatus()
        status.level = bytes([level])
        status.name, status.message, status.hardware_id = name, message, "vlaskills"
        for key, value in values.items():
            text = value if isinstance(value, str) else json.dumps(value, default=str)
            status.values.append(KeyValue(key=key, value=text))
        msg.status.append(status)
        self.diagnostics.publish(msg)
