"""LocalizePose: the 6D pose of a found object from depth, in the camera and base frames."""

from __future__ import annotations

from dataclasses import dataclass

from ..config import FramesConfig
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.geometry import estimate_pose
from ..perception.transforms import StaticTransform
from ..runtime import Perception
from ..types import Frame, Pose6D
from .results import FoundObject

__all__ = ["Localization", "base_transform", "localize_pose"]


@dataclass(frozen=True)
class Localization:
    """The target's pose in the camera optical frame, and in the base frame when configured."""

    target: FoundObject
    pose: Pose6D
    pose_in_base: Pose6D | None = None


def base_transform(frames: FramesConfig, camera_frame: str) -> StaticTransform | None:
    if not frames.base_frame:
        return None
    t, q = frames.camera_translation, frames.camera_rotation
    return StaticTransform(
        frames.base_frame, camera_frame, (t[0], t[1], t[2]), (q[0], q[1], q[2], q[3])
    )


def localize_pose(
    perception: Perception, frame: Frame, target: FoundObject
) -> Localization | SkillFailure:
    """NO_DEPTH / NO_CAMERA_INFO / DEPTH_INVALID / OUT_OF_RANGE, or the pose.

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
    transform = base_transform(perception.config.frames, frame.frame_id)
    return Localization(target, pose, None if transform is None else transform.pose(pose))
