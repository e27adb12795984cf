"""LocalizePose: the 6D pose of a found object from depth, in the camera and base frames."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import FramesConfig
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.centre import LABEL_SHAPES, SHAPES, shape_centre
from ..perception.geometry import estimate_pose
from ..perception.label_overrides import GENERIC_LABELS
from ..perception.tf_buffer import TransformUnavailable
from ..perception.transforms import StaticTransform
from ..runtime import Perception
from ..types import Detections, Frame, Pose6D
from ._pipeline import BOX_LABEL
from .results import FoundObject

__all__ = ["Localization", "base_transform", "localize_pose", "solid_of"]


@dataclass(frozen=True)
class Localization:
    """The target's pose in the camera optical frame, and in the base frame when configured."""

    target: FoundObject
    pose: Pose6D
    pose_in_base: Pose6D | None = None
    seen: Detections | None = None  # what the find saw around it (names a grasp's obstacles)


def base_transform(perception: Perception, frame: Frame) -> StaticTransform | SkillFailure | None:
    """The pose of the frame's camera (``frame.frame_id``) in ``frames.base_frame``.

    With the runtime's TF buffer (``perception.transforms``): looked up at the image's
    stamp (``frame.stamp_ns``), TF_UNAVAILABLE when it cannot be (no extrapolation);
    otherwise the config's fixed camera transform. None without a base frame. Anything
    given in the base frame (poses, grasps, 3D boxes) goes through this one function.
    """
    frames = perception.config.frames
    if not frames.base_frame:
        return None
    if perception.transforms is not None:
        try:
            return perception.transforms.lookup(
                frames.base_frame, frame.frame_id, frame.stamp_ns, frames.tf_wait
            )
        except TransformUnavailable as exc:
            return exc.to_failure({"frame": {"frame_id": frame.frame_id, "source": frame.source}})
    return _fixed(frames, frame.frame_id)


def _fixed(frames: FramesConfig, camera_frame: str) -> StaticTransform:
    t, q = frames.camera_translation, frames.camera_rotation
    return StaticTransform(
        frames.base_frame, camera_frame, (t[0], t[1], t[2]), (q[0], q[1], q[2], q[3])
    )


def localize_pose(
    perception: Perception, frame: Frame, target: FoundObject, seen: Detections | None = None
) -> Localization | SkillFailure:
    """NO_DEPTH / NO_CAMERA_INFO / DEPTH_INVALID / OUT_OF_RANGE / TF_UNAVAILABLE (a base
    frame through a TF buffer that has no transform at the image's stamp), or the pose.

    A target placed already (its ``pose``, or its ``pose_failure``) is not estimated again.
    """
    pose = (
        target.pose
        or target.pose_failure
        or estimate_pose(frame, target.mask, perception.config.pose)
    )
    if isinstance(pose, SkillFailure):
        return SkillFailure(
            pose.code, pose.message, {**pose.evidence, "target": target.evidence()}, pose.hints
        )
    max_depth = perception.config.pose.max_depth
    if pose.position[2] > max_depth:
        return SkillFailure(
            FailureCode.OUT_OF_RANGE,
            f"the {target.label} is {pose.position[2]:.2f} m away, beyond {max_depth:.1f} m",
            {"target": target.evidence(), "position": list(pose.position)},
            (Hint.move_camera("closer", "move closer to the object"),),
        )
    transform = base_transform(perception, frame)
    if isinstance(transform, SkillFailure):
        return _with_target(transform, target)
    pose = _centred(perception, frame, target, pose, transform)
    in_base = None if transform is None else transform.pose(pose)
    return Localization(target, pose, in_base, seen)


def solid_of(perception: Perception, label: str) -> str:
    """The solid a detector label names: "cylinder", "sphere", "box", or "" for none.

    The label mapping decides first (a cup, mug, bottle or can is a kind of cylinder, a
    ball of sphere; a shape label is its own solid), then :data:`LABEL_SHAPES` (fruit,
    books). A given box and catch-all labels ("object") name no solid.
    """
    key = label.strip().lower()
    if key in SHAPES:
        return key
    if label == BOX_LABEL or key in GENERIC_LABELS:
        return ""
    matcher = perception.text_matcher
    matcher.load()
    for match in matcher.match(label, SHAPES):  # "hypernym": the solid is more general
        if match.method in ("exact", "synonym", "hypernym"):
            return match.label
    return LABEL_SHAPES.get(key, "")


def _centred(
    perception: Perception,
    frame: Frame,
    target: FoundObject,
    pose: Pose6D,
    transform: StaticTransform | None,
) -> Pose6D:
    """``pose`` at its solid's centre when the label names a solid (pose.centre says
    which centre, or why the surface centroid stayed); up is the base frame's +z."""
    if pose.centre is not None or frame.depth is None or frame.intrinsics is None:
        return pose
    up = None
    if transform is not None and pose.frame_id == transform.child:
        up = transform.inverse().vector((0.0, 0.0, 1.0))
    shape = solid_of(perception, target.label)
    config = perception.config.pose
    # once per frame and object: a grasp after the localize reuses the fit
    key = (
        target.bbox,
        target.label,
        target.mask_source,
        pose.position,
        pose.orientation,
        shape,
        repr(config),
        None if up is None else tuple(float(v) for v in up),
    )
    return perception.frame_cache.get_or_compute(
        frame,
        "centre",
        key,
        lambda: shape_centre(frame, target.mask, pose, shape, config, up=up),
    )


def _with_target(failure: SkillFailure, target: FoundObject) -> SkillFailure:
    evidence = {**failure.evidence, "target": target.evidence()}
    return SkillFailure(failure.code, failure.message, evidence, failure.hints)
