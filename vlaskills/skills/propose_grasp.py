"""ProposeGrasp: a parallel-jaw grasp from an object's pose and extents.

Gripper frame convention: z is the approach direction (from the palm towards
the object), y is the closing direction of the fingers, x = y × z.

Shape decides the strategy. An object whose major axis stands within
``upright_tolerance_deg`` of vertical (a bottle, a cup) is taken from the side:
the approach is horizontal, from the camera's side, and the fingers close
across the object's width. Anything else (a box, a book, a lying bottle) is
taken top-down, closing across its narrower horizontal extent. "Vertical" is
the base frame's +z when a camera → base transform is configured; without one
the camera is assumed level, so up is the optical frame's -y.

The pose is of the visible surface, so the grasp point is pushed into the
object: by half its width for a side grasp, by ``finger_depth`` (at most half
the height) for a top-down one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import GraspConfig
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.geometry import quaternion_to_rotation, rotation_to_quaternion
from ..perception.transforms import StaticTransform
from ..types import Pose6D

__all__ = ["Grasp", "propose_grasp"]


@dataclass(frozen=True)
class Grasp:
    pose: Pose6D  # gripper at the grasp, in the object's pose frame
    pre_grasp: Pose6D  # the same orientation, backed off along the approach
    approach: tuple[float, float, float]  # unit vector, same frame
    width: float  # metres to open the fingers (object width + clearance)
    strategy: str  # "side" | "top_down"
    object_width: float  # the measured extent the fingers close across


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _up_vector(pose: Pose6D, base: StaticTransform | None) -> np.ndarray:
    if base is not None and pose.frame_id == base.child:
        return base.inverse().vector((0.0, 0.0, 1.0))  # base +z, in camera coordinates
    return np.array([0.0, -1.0, 0.0])  # a level camera: up is -y of the optical frame


def propose_grasp(
    pose: Pose6D, config: GraspConfig, base: StaticTransform | None = None
) -> Grasp | SkillFailure:
    """A grasp for an object at ``pose`` with ``pose.extents`` (major, middle, minor)."""
    axes = quaternion_to_rotation(pose.orientation)
    extents = np.asarray(pose.extents, float)
    centre = np.asarray(pose.position, float)
    up = _unit(_up_vector(pose, base))
    major = axes[:, 0]
    tilt = math.degrees(math.acos(min(1.0, abs(float(major @ up)))))
    evidence = {
        "extents": [round(float(e), 4) for e in extents],
        "tilt_deg": round(tilt, 1),
        "max_opening": config.max_opening,
        "position": [round(float(v), 4) for v in centre],
    }
    if not np.all(np.isfinite(extents)) or extents.max() <= 0:
        return SkillFailure(
            FailureCode.GRASP_INFEASIBLE,
            "the object has no measured extent",
            evidence,
            (Hint.fix_input("localize the object with depth first", "depth"),),
        )
    if config.max_reach > 0 and base is not None and pose.frame_id == base.child:
        reach = float(np.linalg.norm(base.point(centre)))
        if reach > config.max_reach:
            return SkillFailure(
                FailureCode.OUT_OF_RANGE,
                f"the object is {reach:.2f} m from the base, beyond the "
                f"{config.max_reach:.2f} m reach",
                {**evidence, "reach": round(reach, 3)},
                (Hint.move_camera("closer", "move the robot closer to the object"),),
            )
    if tilt <= config.upright_tolerance_deg:
        strategy = "side"
        view = _unit(centre - up * float(centre @ up))  # from the camera, horizontally
        approach = view
        closing = _unit(np.cross(up, approach))
        width = float(extents[1])  # across an upright object: its middle extent
        grasp_point = centre + approach * width / 2
    else:
        strategy = "top_down"
        approach = -up
        # close across the narrower horizontal principal axis; the minor axis of a visible
        # surface is its depth relief, not a width, so it only stands in when no other is
        # horizontal (then the object is taken as round: its middle extent)
        candidates = []
        for i in (0, 1):
            axis = axes[:, i] - up * float(axes[:, i] @ up)
            if np.linalg.norm(axis) > 0.5:
                candidates.append((float(extents[i]), _unit(axis)))
        if not candidates:
            axis = axes[:, 2] - up * float(axes[:, 2] @ up)
            candidates.append((float(extents[1]), _unit(axis)))
        width, closing = min(candidates, key=lambda c: c[0])
        height = float(np.max(np.abs(axes.T @ up) * extents))
        grasp_point = centre + approach * min(config.finger_depth, height / 2)
    opening = width + config.clearance
    if opening > config.max_opening or width < config.min_opening:
        return SkillFailure(
            FailureCode.GRASP_INFEASIBLE,
            f"a {strategy.replace('_', '-')} grasp needs {opening * 100:.1f} cm but the gripper "
            f"opens {config.max_opening * 100:.1f} cm",
            {**evidence, "needed_opening": round(opening, 4), "strategy": strategy},
            (
                Hint.fix_setup("", "use a wider gripper or a two-handed grasp"),
                Hint.advice("push the object to turn its narrow side"),
            ),
        )
    x_axis = np.cross(closing, approach)
    rotation = np.column_stack([x_axis, closing, approach])
    orientation = rotation_to_quaternion(rotation)
    at = (float(grasp_point[0]), float(grasp_point[1]), float(grasp_point[2]))
    back = grasp_point - approach * config.pre_grasp_distance
    return Grasp(
        pose=Pose6D(at, orientation, pose.frame_id, extents=pose.extents),
        pre_grasp=Pose6D(
            (float(back[0]), float(back[1]), float(back[2])), orientation, pose.frame_id
        ),
        approach=(float(approach[0]), float(approach[1]), float(approach[2])),
        width=round(min(opening, config.max_opening), 4),
        strategy=strategy,
        object_width=round(width, 4),
    )
