"""vlaskills results → ROS messages (Detection2D/3DArray, instance masks, poses, markers, results).

The same objects as the Python results and the DESIGN.md JSON, field for field:
boxes in pixels (a Detection2D's centre and size from the xyxy box), poses in
metres with quaternions xyzw, in the pose's own frame (``frame_id``: the camera
optical frame, or the base frame for ``*_in_base``). Message packages are
imported on first use, so importing this module needs no ROS.

Identity and 3D (continuous mode, :mod:`vlaskills.ros.instances`):

- ``Detection2D.id`` and ``Detection3D.id`` are the object's track id as a
  decimal string ("7"; "" only where no tracker ran); the instance-mask image
  (mono16, the colour image's size, stamp and frame) holds 7 on that object's
  mask pixels and 0 elsewhere;
- a Detection3D exists only for a detection with a 3D box (a real mask with
  depth); its ``bbox`` is the percentile box of the mask's depth points, axis-
  aligned in the camera optical frame (:mod:`vlaskills.perception.box3d`: the
  visible surface's extent), ``bbox.center.orientation`` identity;
- UNKNOWN 3D: a hypothesis's ``pose`` is the object's fitted 6D pose when it has
  one (covariance all 0: not estimated). Without one, the pose is not an
  estimate and says so: ``pose.covariance`` is -1 in all 36 entries (test
  ``covariance[0] < 0``), the position 0 and the orientation identity (0, 0, 0, 1).
  No NaN: messages compare equal and serialise to JSON (rosbridge) as they are.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

from ..failures import SkillFailure
from ..perception.transforms import StaticTransform
from ..skills.localize_pose import Localization
from ..skills.propose_grasp import Grasp
from ..skills.registry import GraspPlan, Outcome, VerifiedObject
from ..skills.results import FindResult, FoundObject
from ..skills.verify_object import Verification
from ..types import Detections, Pose6D
from .instances import Instance, instance_image

__all__ = [
    "UNKNOWN_COVARIANCE",
    "action_result",
    "detection_3d_array",
    "detection_array",
    "failure_msg",
    "header",
    "instance_mask_image",
    "marker_array",
    "pose_stamped",
]

UNKNOWN_COVARIANCE = (-1.0,) * 36  # a hypothesis pose that is no estimate (see above)
TARGET_RGBA = (0.1, 0.9, 0.2, 0.6)
CANDIDATE_RGBA = (1.0, 0.7, 0.0, 0.4)


def header(stamp_ns: int, frame_id: str) -> Any:
    """std_msgs/Header from integer nanoseconds and a frame name."""
    from std_msgs.msg import Header

    msg = Header()
    msg.stamp.sec, msg.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.frame_id = frame_id
    return msg


def _with_frame(head: Any, frame_id: str) -> Any:
    from std_msgs.msg import Header

    msg = Header()
    msg.stamp = head.stamp
    msg.frame_id = frame_id
    return msg


def _set_pose(target: Any, pose: Pose6D) -> None:
    """Fill a geometry_msgs/Pose from a Pose6D (metres, xyzw)."""
    p, q = pose.position, pose.orientation
    target.position.x, target.position.y, target.position.z = p
    target.orientation.x, target.orientation.y = q[0], q[1]
    target.orientation.z, target.orientation.w = q[2], q[3]


def pose_stamped(pose: Pose6D, head: Any) -> Any:
    """geometry_msgs/PoseStamped in the pose's own frame, stamped like ``head``."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header = _with_frame(head, pose.frame_id)
    _set_pose(msg.pose, pose)
    return msg


def object_pose_msg(pose: Pose6D, head: Any) -> Any:
    from vlaskills_interfaces.msg import ObjectPose

    msg = ObjectPose()
    msg.pose = pose_stamped(pose, head)
    msg.extents.x, msg.extents.y, msg.extents.z = pose.extents
    msg.valid_depth_fraction = float(pose.valid_depth_fraction)
    msg.points_used = int(pose.points_used)
    msg.residual = float(pose.residual)
    return msg


def found_object_msg(found: FoundObject, head: Any) -> Any:
    from vlaskills_interfaces.msg import FoundObject as FoundObjectMsg

    msg = FoundObjectMsg()
    msg.label, msg.query, msg.score = found.label, found.query, float(found.score)
    msg.bbox = [float(v) for v in found.bbox]
    msg.mask_area = int(found.mask_area)
    centroid = found.mask_centroid
    msg.mask_centroid = [math.nan, math.nan] if centroid is None else [float(v) for v in centroid]
    msg.mask_source = found.mask_source
    if found.pose is not None:
        msg.has_pose = True
        msg.pose = object_pose_msg(found.pose, head)
    return msg


def failure_msg(failure: SkillFailure | None) -> Any:
    """vlaskills_interfaces/Failure; an empty one (code '') for None."""
    from vlaskills_interfaces.msg import Candidate, Failure

    msg = Failure()
    if failure is None:
        return msg
    msg.code, msg.message = failure.code.value, failure.message
    msg.hints = failure.hint_texts()
    msg.evidence_json = json.dumps(dict(failure.evidence), default=str)
    for seen in failure.evidence.get("candidates", ()) or ():
        if not isinstance(seen, dict):
            continue
        c = Candidate()
        c.label = str(seen.get("label", ""))
        c.score = float(seen.get("score", 0.0))
        box = seen.get("bbox") or (0.0, 0.0, 0.0, 0.0)
        c.bbox = [float(v) for v in box][:4]
        position = seen.get("position")
        if position is not None and len(position) == 3:
            c.has_position = True
            c.position.x, c.position.y, c.position.z = (float(v) for v in position)
        msg.candidates.append(c)
    return msg


def verification_msg(v: Verification) -> Any:
    from vlaskills_interfaces.msg import Verification as VerificationMsg

    msg = VerificationMsg()
    msg.description, msg.passed = v.description, bool(v.passed)
    msg.probability, msg.margin, msg.verifier = float(v.probability), float(v.margin), v.verifier
    msg.prompts = [p for p, _ in v.scores]
    msg.scores = [float(s) for _, s in v.scores]
    return msg


def grasp_msg(g: Grasp, head: Any) -> Any:
    from vlaskills_interfaces.msg import Grasp as GraspMsg

    msg = GraspMsg()
    msg.strategy = g.strategy
    msg.pose = pose_stamped(g.pose, head)
    msg.pre_grasp = pose_stamped(g.pre_grasp, head)
    msg.approach.x, msg.approach.y, msg.approach.z = g.approach
    msg.width, msg.object_width = float(g.width), float(g.object_width)
    return msg


def _hypothesis(label: str, score: float, pose: Pose6D | None) -> Any:
    """One ObjectHypothesisWithPose: the fitted pose, or the unknown-3D convention."""
    from vision_msgs.msg import ObjectHypothesisWithPose

    hyp = ObjectHypothesisWithPose()
    hyp.hypothesis.class_id, hyp.hypothesis.score = label, float(score)
    if pose is not None:
        _set_pose(hyp.pose.pose, pose)
    else:
        hyp.pose.pose.orientation.w = 1.0
        hyp.pose.covariance = list(UNKNOWN_COVARIANCE)
    return hyp


def _detection(
    head: Any, xyxy: Sequence[float], label: str, score: float, pose: Any, track_id: str = ""
) -> Any:
    from vision_msgs.msg import Detection2D

    x1, y1, x2, y2 = (float(v) for v in xyxy)
    det = Detection2D()
    det.header = head
    det.id = track_id
    det.bbox.center.position.x, det.bbox.center.position.y = (x1 + x2) / 2, (y1 + y2) / 2
    det.bbox.size_x, det.bbox.size_y = x2 - x1, y2 - y1
    det.results.append(_hypothesis(label, score, pose))
    return det


def detection_array(
    head: Any, found: Sequence[FoundObject] | Sequence[Instance] | Detections
) -> Any:
    """vision_msgs/Detection2DArray: one Detection2D per object, in order (the target first).

    Each detection has one hypothesis: class_id = the detector's label, score in
    [0, 1], and the object's pose (camera optical frame) when it has one, else
    the unknown-3D convention (covariance -1). Instances carry their track id.
    """
    from vision_msgs.msg import Detection2DArray

    msg = Detection2DArray()
    msg.header = head
    if isinstance(found, Detections):
        for i in range(len(found)):
            msg.detections.append(
                _detection(head, found.xyxy[i], found.labels[i], float(found.scores[i]), None)
            )
        return msg
    for f in found:
        track_id = f.id_text if isinstance(f, Instance) else ""
        msg.detections.append(_detection(head, f.bbox, f.label, f.score, f.pose, track_id))
    return msg


def detection_3d_array(
    head: Any, instances: Sequence[Instance], target: StaticTransform | None = None
) -> Any:
    """vision_msgs/Detection3DArray: a Detection3D per instance with a 3D box, in order.

    bbox: the box of the mask's depth points (centre, size in metres), in the camera
    optical frame (``head.frame_id``, orientation identity) or, with ``target`` (the
    camera's pose in the target frame at the image's stamp), in ``target.parent``:
    the centre moved there and the orientation the camera's (the box's axes stay the
    optical frame's), the hypothesis pose moved too. id and hypothesis as the
    instance's Detection2D. Instances without a 3D box are left out.
    """
    from vision_msgs.msg import Detection3D, Detection3DArray

    msg = Detection3DArray()
    msg.header = head if target is None else _with_frame(head, target.parent)
    for inst in instances:
        if inst.box3d is None:
            continue
        det = Detection3D()
        det.header = msg.header
        det.id = inst.id_text
        centre = det.bbox.center
        pose = inst.pose
        if target is None:
            centre.position.x, centre.position.y, centre.position.z = inst.box3d.centre
            centre.orientation.w = 1.0
        else:
            p = target.point(inst.box3d.centre)
            centre.position.x, centre.position.y, centre.position.z = (float(v) for v in p)
            q = centre.orientation
            q.x, q.y, q.z, q.w = target.rotation
            if pose is not None and pose.frame_id == target.child:
                pose = target.pose(pose)
        det.bbox.size.x, det.bbox.size.y, det.bbox.size.z = inst.box3d.size
        det.results.append(_hypothesis(inst.label, inst.score, pose))
        msg.detections.append(det)
    return msg


def instance_mask_image(head: Any, instances: Sequence[Instance], height: int, width: int) -> Any:
    """sensor_msgs/Image mono16, ``height`` x ``width``: track id on each instance's mask
    pixels, 0 elsewhere (:func:`vlaskills.ros.instances.instance_image`)."""
    from ..sources.conversions import image_from_array

    msg = image_from_array(instance_image(instances, height, width), "16UC1", head)
    msg.encoding = "mono16"  # the same layout: one little- or host-endian uint16 per pixel
    return msg


def marker_array(head: Any, found: Sequence[FoundObject], ns: str = "vlaskills") -> Any:
    """visualization_msgs/MarkerArray for RViz: DELETEALL, then per posed object a box
    (its extents, in metres) and a label; the first object is the target (green)."""
    from visualization_msgs.msg import Marker, MarkerArray

    msg = MarkerArray()
    clear = Marker()
    clear.header, clear.ns, clear.action = head, ns, Marker.DELETEALL
    msg.markers.append(clear)
    for i, f in enumerate(found):
        if f.pose is None:
            continue
        rgba = TARGET_RGBA if i == 0 else CANDIDATE_RGBA
        box = Marker()
        box.header = _with_frame(head, f.pose.frame_id)
        box.ns, box.id, box.type, box.action = ns, 2 * i, Marker.CUBE, Marker.ADD
        _set_pose(box.pose, f.pose)
        box.scale.x, box.scale.y, box.scale.z = (max(float(e), 0.01) for e in f.pose.extents)
        box.color.r, box.color.g, box.color.b, box.color.a = rgba
        msg.markers.append(box)
        text = Marker()
        text.header = box.header
        text.ns, text.id, text.action = ns, 2 * i + 1, Marker.ADD
        text.type = Marker.TEXT_VIEW_FACING
        _set_pose(text.pose, f.pose)
        text.pose.position.y -= max(float(f.pose.extents[0]) / 2, 0.05)  # above: -y is up
        text.scale.z = 0.06
        text.color.r = text.color.g = text.color.b = text.color.a = 1.0
        text.text = f"{f.label} {f.score:.2f}"
        msg.markers.append(text)
    return msg


def outcome_objects(outcome: Outcome) -> list[FoundObject]:
    """The located objects of an outcome, the target first (none for a failure)."""
    if isinstance(outcome, FindResult):
        return list(outcome.candidates)
    if isinstance(outcome, Localization):
        return [outcome.target]
    if isinstance(outcome, VerifiedObject):
        return [outcome.target]
    if isinstance(outcome, GraspPlan):
        return [outcome.localization.target]
    return []


def action_result(result_type: type, outcome: Outcome, head: Any, result_json: str) -> Any:
    """An action's Result: success, header, failure, the JSON envelope and the typed fields."""
    result = result_type()
    result.header = head
    result.result_json = result_json
    result.success = not isinstance(outcome, SkillFailure)
    if isinstance(outcome, SkillFailure):
        result.failure = failure_msg(outcome)
        return result
    if isinstance(outcome, FindResult):
        result.target = found_object_msg(outcome.target, head)
        result.candidates = [found_object_msg(c, head) for c in outcome.candidates]
        if hasattr(result, "pose_failure"):
            result.pose_failure = failure_msg(outcome.pose_failure)
        if hasattr(result, "steps") and outcome.grounding is not None:
            result.steps = list(outcome.grounding.steps)
            result.unevaluated = list(outcome.grounding.unevaluated)
    elif isinstance(outcome, Localization):
        result.target = found_object_msg(outcome.target, head)
        result.pose = object_pose_msg(outcome.pose, head)
        if outcome.pose_in_base is not None:
            result.has_pose_in_base = True
            result.pose_in_base = object_pose_msg(outcome.pose_in_base, head)
    elif isinstance(outcome, VerifiedObject):
        result.target = found_object_msg(outcome.target, head)
        result.verification = verification_msg(outcome.verification)
    elif isinstance(outcome, GraspPlan):
        result.target = found_object_msg(outcome.localization.target, head)
        result.pose = object_pose_msg(outcome.localization.pose, head)
        result.grasp = grasp_msg(outcome.grasp, head)
        if outcome.grasp_in_base is not None:
            result.has_grasp_in_base = True
            result.grasp_in_base = grasp_msg(outcome.grasp_in_base, head)
    return result
