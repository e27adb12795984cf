"""Evaluation metrics: query outcomes, detection matching, symmetric pose errors, grasps.

Conventions: boxes pixel xyxy; positions metres, errors reported in millimetres;
angles in degrees; rotations (3, 3) with the object's axes as columns, in the
camera optical frame.

Orientation error respects each shape's symmetry:

- sphere: none (no orientation);
- cylinder: the axis only, sign-free: ``acos(|a_est . a_true|)``, for cylinders
  long enough that the axis is the principal (major) axis of what is seen;
- box: the geodesic angle ``acos((tr(R_est^T R_true G) - 1) / 2)`` minimised over
  the box's proper symmetries G: the 4 half-turns of a box with three different
  edges, 8 with two equal edges, the 24 rotations of a cube (edges within
  ``EQUAL_EDGE_TOLERANCE`` count as equal). The estimate's axes are matched to the
  box's edges longest first, as a principal-axes frame orders them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..perception.boxes import box_iou
from ..perception.geometry import quaternion_to_rotation
from .cases import ObjectTruth, PoseTruth, QueryCase

__all__ = [
    "ELONGATION",
    "EQUAL_EDGE_TOLERANCE",
    "OUTCOMES",
    "DetectionMatch",
    "GraspCheck",
    "axis_error_deg",
    "box_symmetries",
    "check_grasp",
    "classify",
    "match_detections",
    "principal_axis",
    "rotation_error_deg",
    "truth_for_box",
]

OUTCOMES = (
    "correct_target",
    "correct_failure",
    "wrong_target",
    "wrong_failure",
    "spurious_failure",
)
EQUAL_EDGE_TOLERANCE = 0.1  # relative: edges within 10 % are interchangeable
ELONGATION = 1.5  # an object is elongated when its longest size is 1.5x the next
MATCH_IOU = 0.5


def truth_for_box(
    bbox: Sequence[float], objects: Sequence[ObjectTruth], min_iou: float = MATCH_IOU
) -> ObjectTruth | None:
    """The labelled object whose box overlaps ``bbox`` most, if by at least ``min_iou``."""
    if not objects:
        return None
    iou = box_iou(
        np.asarray([bbox], np.float32), np.asarray([o.bbox for o in objects], np.float32)
    )[0]
    best = int(np.argmax(iou))
    return objects[best] if iou[best] >= min_iou else None


def classify(case: QueryCase, failure_code: str | None, target: ObjectTruth | None) -> str:
    """One of OUTCOMES for a query answered with a failure code or a target (or neither).

    A result whose box matches no labelled object counts as a wrong target.
    """
    if failure_code is not None:
        if failure_code in case.failures:
            return "correct_failure"
        return "wrong_failure" if case.failures else "spurious_failure"
    if target is not None and target.id in case.targets:
        return "correct_target"
    return "wrong_target"


@dataclass(frozen=True)
class DetectionMatch:
    """Detections against labels at one IoU: true/false positives and misses (indices)."""

    true_positives: tuple[tuple[int, int], ...]  # (detection index, object id)
    false_positives: tuple[int, ...]
    missed: tuple[int, ...]  # object ids


def match_detections(
    xyxy: np.ndarray,
    scores: np.ndarray,
    labels: Sequence[str],
    objects: Sequence[ObjectTruth],
    accepts: Mapping[str, set[str]],
    iou_threshold: float = MATCH_IOU,
) -> DetectionMatch:
    """Greedy COCO-style matching, best score first, within compatible classes.

    accepts: object label → the detector labels that count as it. Each object is
    matched at most once; an unmatched detection is a false positive.
    """
    order = np.argsort(-np.asarray(scores), kind="stable")
    iou = box_iou(np.asarray(xyxy, np.float32), np.asarray([o.bbox for o in objects], np.float32))
    taken: set[int] = set()
    hits: list[tuple[int, int]] = []
    false: list[int] = []
    for i in order:
        best, best_iou = -1, iou_threshold
        for j, obj in enumerate(objects):
            if j in taken or labels[i] not in accepts.get(obj.label, set()):
                continue
            if iou[i, j] >= best_iou:
                best, best_iou = j, float(iou[i, j])
        if best < 0:
            false.append(int(i))
        else:
            taken.add(best)
            hits.append((int(i), objects[best].id))
    missed = tuple(o.id for j, o in enumerate(objects) if j not in taken)
    return DetectionMatch(tuple(hits), tuple(false), missed)


def _angle(cos: float) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, cos))))


def axis_error_deg(estimate: np.ndarray, truth: np.ndarray) -> float:
    """Angle between two axes, ignoring their signs (0..90 degrees)."""
    a = np.asarray(estimate, float) / np.linalg.norm(estimate)
    b = np.asarray(truth, float) / np.linalg.norm(truth)
    return _angle(abs(float(a @ b)))


def principal_axis(pose: PoseTruth) -> np.ndarray | None:
    """(3,) the long axis of an elongated object (longest size >= ELONGATION x the next)."""
    dims = np.asarray(pose.dimensions, float)
    if pose.shape == "sphere" or dims.max() <= 0:
        return None
    order = np.argsort(-dims, kind="stable")
    if dims[order[0]] < ELONGATION * dims[order[1]]:
        return None
    return np.asarray(quaternion_to_rotation(pose.orientation)[:, order[0]])


def box_symmetries(dimensions: Sequence[float] | np.ndarray) -> list[np.ndarray]:
    """Proper rotations (3, 3) mapping a box with edges ``dimensions`` (sorted) onto itself."""
    dims = np.asarray(dimensions, float)
    out = []
    for perm in itertools.permutations(range(3)):
        if not all(
            abs(dims[p] - dims[i]) <= EQUAL_EDGE_TOLERANCE * max(dims[i], dims[p], 1e-9)
            for i, p in enumerate(perm)
        ):
            continue
        for signs in itertools.product((1.0, -1.0), repeat=3):
            g = np.zeros((3, 3))
            for i, p in enumerate(perm):
                g[p, i] = signs[i]
            if np.linalg.det(g) > 0:
                out.append(g)
    return out


def _sorted_frame(pose: PoseTruth) -> tuple[np.ndarray, np.ndarray]:
    """The truth's rotation with its axes ordered longest edge first (kept proper)."""
    dims = np.asarray(pose.dimensions, float)
    order = np.argsort(-dims, kind="stable")
    rotation = quaternion_to_rotation(pose.orientation)[:, order]
    if np.linalg.det(rotation) < 0:
        rotation[:, 2] = -rotation[:, 2]
    return rotation, dims[order]


def rotation_error_deg(estimate: np.ndarray, truth: PoseTruth) -> float | None:
    """Symmetry-aware orientation error of an estimated frame (3, 3), in degrees.

    None for spheres and for squat cylinders (see the module docstring).
    """
    if truth.shape == "sphere":
        return None
    if truth.shape == "cylinder":  # the axis is all there is; only a long one is the major
        axis = principal_axis(truth)
        return None if axis is None else axis_error_deg(np.asarray(estimate)[:, 0], axis)
    rotation, dims = _sorted_frame(truth)
    relative = np.asarray(estimate).T @ rotation
    best = max(float(np.trace(relative @ g)) for g in box_symmetries(dims))
    return _angle((best - 1.0) / 2.0)


@dataclass(frozen=True)
class GraspCheck:
    """Is a grasp physically sensible for the true object? Widths in metres."""

    inside: bool  # the grasp point lies within the object (plus tolerance)
    width_ok: bool  # the opening clears the true width across the fingers and fits the gripper
    true_width: float  # the object's true extent along the closing direction
    opening: float

    @property
    def valid(self) -> bool:
        return self.inside and self.width_ok


def _extent_along(pose: PoseTruth, direction: np.ndarray) -> float:
    axes = quaternion_to_rotation(pose.orientation)
    dims = np.asarray(pose.dimensions, float)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    if pose.shape == "sphere":
        return float(dims[0])
    if pose.shape == "cylinder":
        along = abs(float(d @ axes[:, 2]))
        return float(dims[0] * math.sqrt(max(0.0, 1 - along**2)) + dims[2] * along)
    return float(np.abs(d @ axes) @ dims)


def check_grasp(
    position: Sequence[float] | np.ndarray,
    closing: Sequence[float] | np.ndarray,
    opening: float,
    truth: PoseTruth,
    max_opening: float,
    tolerance: float = 0.01,
) -> GraspCheck:
    """Check a grasp at ``position`` (metres), fingers closing along ``closing`` (3,).

    inside: the point is within the object's true shape grown by ``tolerance`` metres.
    width_ok: true width along the closing direction <= opening <= max_opening.
    """
    axes = quaternion_to_rotation(truth.orientation)
    local = axes.T @ (np.asarray(position, float) - np.asarray(truth.position, float))
    half = np.asarray(truth.dimensions, float) / 2
    if truth.shape == "sphere":
        inside = float(np.linalg.norm(local)) <= half[0] + tolerance
    elif truth.shape == "cylinder":
        radial = float(np.hypot(local[0], local[1]))
        inside = radial <= half[0] + tolerance and abs(local[2]) <= half[2] + tolerance
    else:
        inside = bool(np.all(np.abs(local) <= half + tolerance))
    width = _extent_along(truth, np.asarray(closing, float))
    return GraspCheck(
        inside, width <= opening + 1e-6 and opening <= max_opening + 1e-6, width, opening
    )
