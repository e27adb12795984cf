"""A frame's published objects with identity: boxes, real masks, 3D boxes, track ids.

Continuous mode turns what a frame gave — the detector's :class:`~vlaskills.types.
Detections` (no query) or a skill's located objects (the target first) — into
:class:`Instance` values, runs the camera stream's tracker over them
(:mod:`vlaskills.perception.tracking`) and hands them to the outputs, which
write the same id into Detection2D.id, Detection3D.id and the instance-mask image.

Masks: only a segmentation counts. A detector's own masks (``Detections.masks``,
e.g. ``depth_objects``) and a segmenter's are kept; a box-as-mask (a candidate
with ``mask_source: box``, or a detector without masks) is not a mask: such an
instance has no pixels in the instance image and no 3D box (a box's depth
readings mix the object with what is behind it), only its 2D box.
3D: :func:`vlaskills.perception.box3d.mask_box3d` over the mask's depth, with the
``pose`` section's depth range and ``min_points``; no depth, no intrinsics or too
few readings: no 3D box.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..config import PoseConfig
from ..failures import SkillFailure
from ..perception.box3d import Box3D, mask_box3d
from ..perception.tracking import Tracker
from ..perception.transforms import StaticTransform
from ..runtime import Perception
from ..skills.localize_pose import base_transform
from ..skills.results import FoundObject
from ..types import Detections, Frame, Pose6D

__all__ = ["Instance", "instance_image", "instances_of", "tracked"]

BOX_MASK = "box"  # FoundObject.mask_source of a box-as-mask


@dataclass(frozen=True, eq=False)
class Instance:
    """One published object. bbox: pixel xyxy; mask: (H, W) bool segmentation or None;
    pose: its fitted 6D pose, if any; box3d: camera optical frame; track_id: 0 = none."""

    bbox: tuple[float, float, float, float]
    label: str
    score: float
    mask: np.ndarray | None = None
    pose: Pose6D | None = None
    box3d: Box3D | None = None
    track_id: int = 0

    @property
    def id_text(self) -> str:
        """The id as Detection2D.id / Detection3D.id carry it ('' without a track)."""
        return str(self.track_id) if self.track_id else ""


def _box3d(frame: Frame, mask: np.ndarray | None, pose: PoseConfig) -> Box3D | None:
    if mask is None or frame.depth is None or frame.intrinsics is None:
        return None
    if mask.shape != frame.depth.shape:
        return None
    return mask_box3d(
        frame.depth,
        frame.intrinsics,
        mask,
        min_depth=pose.min_depth,
        max_depth=pose.max_depth,
        min_points=pose.min_points,
    )


def instances_of(
    frame: Frame, found: Sequence[FoundObject] | Detections, pose: PoseConfig
) -> list[Instance]:
    """The frame's objects in publishing order, each with its real mask and 3D box."""
    out = []
    if isinstance(found, Detections):
        for i in range(len(found)):
            mask = None if found.masks is None else found.masks[i]
            box = tuple(float(v) for v in found.xyxy[i])
            out.append(
                Instance(
                    (box[0], box[1], box[2], box[3]),
                    found.labels[i],
                    float(found.scores[i]),
                    mask,
                    None,
                    _box3d(frame, mask, pose),
                )
            )
        return out
    for f in found:
        mask = None if f.mask_source == BOX_MASK else f.mask
        out.append(Instance(f.bbox, f.label, f.score, mask, f.pose, _box3d(frame, mask, pose)))
    return out


def tracked(tracker: Tracker, frame: Frame, instances: Sequence[Instance]) -> list[Instance]:
    """``instances`` with the track ids ``tracker`` gives them on this frame.

    The 3D box's depth (else the fitted pose's) keeps objects of one class at
    different distances apart (TrackerParams.max_depth_gap_m).
    """
    depths: list[float | None] = []
    for inst in instances:
        if inst.box3d is not None:
            depths.append(inst.box3d.centre[2])
        elif inst.pose is not None and inst.pose.frame_id == frame.frame_id:
            depths.append(inst.pose.position[2])
        else:
            depths.append(None)
    ids = tracker.update(
        [inst.bbox for inst in instances],
        [inst.label for inst in instances],
        frame.stamp_ns,
        depths,
    )
    return [replace(inst, track_id=i) for inst, i in zip(instances, ids, strict=True)]


def instance_image(instances: Sequence[Instance], height: int, width: int) -> np.ndarray:
    """(height, width) uint16: each instance's mask pixels hold its track id, 0 elsewhere.

    Where masks overlap, the earlier instance keeps the pixel (the target comes
    first). Instances without a mask or a track id leave no pixels.
    """
    image = np.zeros((height, width), np.uint16)
    for inst in instances:
        if inst.mask is None or not inst.track_id or inst.mask.shape != (height, width):
            continue
        image[inst.mask & (image == 0)] = inst.track_id
    return image


def target_of(
    perception: Perception, frame: Frame, instances: Sequence[Instance], logger: Any
) -> StaticTransform | None:
    """The camera's pose in the base (target) frame at the frame's stamp, for the 3D
    detections; None when no instance has a 3D box (no TF wait then), without a base
    frame, or when TF cannot give it (logged: the 3D detections then stay in the camera
    optical frame their header names)."""
    if not any(inst.box3d is not None for inst in instances):
        return None
    found = base_transform(perception, frame)
    if isinstance(found, SkillFailure):
        logger.warning(
            f"3D detections in {frame.frame_id}: {found.message}", throttle_duration_sec=5.0
        )
        return None
    return found
