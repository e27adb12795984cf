"""ProposeGrasp: a parallel-jaw grasp from an object's pose and extents, checked against the scene.

Gripper frame convention: z is the approach direction (from the palm towards
the object), y is the closing direction of the fingers, x = y × z.

Shape decides the first strategy. An object whose major axis stands within
``upright_tolerance_deg`` of vertical (a bottle, a cup) is taken from the side:
the approach is horizontal, from the camera's side, and the fingers close
across the object's width. Anything else (a box, a book, a lying bottle) is
taken top-down, closing across its narrower horizontal extent. "Vertical" is
the base frame's +z when a camera → base transform is configured; without one
the camera is assumed level, so up is the optical frame's -y.

Where the pose is of the visible surface (``pose.centre`` absent or
"surface_centroid"), the grasp point is pushed into the object: by half its
width for a side grasp, by ``finger_depth`` (at most half the height) for a
top-down one. Where it is a fitted solid's centre (localize_pose's
"cylinder_axis", "sphere_centre", "box_centre"), a side grasp is at the centre
and a top-down one ``finger_depth`` below the top.

With a :class:`~vlaskills.perception.grasp_scene.GraspScene` (``config.check_scene``:
the support under the object and the depth points near it), each strategy is checked:
fingers whose lowest corner would go below ``support_margin`` above the support are
lifted while they still overlap the object by ``min_grip``; fingers or palm that would
meet a neighbour's points, at the grasp or on the way in, rule the strategy out, and
the other one is tried (a round object also from either side). When none is free the
answer is GRASP_INFEASIBLE with each obstacle (what, where, the clearance) in evidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import GraspConfig
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.boxes import box_iou
from ..perception.geometry import quaternion_to_rotation, rotation_to_quaternion
from ..perception.grasp_scene import (
    SUPPORT,
    Collision,
    GraspScene,
    Gripper,
    collisions,
    finger_corners,
    scene_around,
    support_clearance,
)
from ..perception.transforms import StaticTransform
from ..types import Frame, Pose6D
from .localize_pose import Localization

__all__ = ["Grasp", "grasp_scene", "propose_grasp"]

_ROUND = ("cylinder_axis", "sphere_centre")  # taken from any side: their width is a diameter


@dataclass(frozen=True)
class Grasp:
    pose: Pose6D  # gripper at the grasp, in the object's pose frame
    pre_grasp: Pose6D  # the same orientation, backed off along the approach
    approach: tuple[float, float, float]  # unit vector, same frame
    width: float  # metres to open the fingers (object width + clearance)
    strategy: str  # "side" | "top_down"
    object_width: float  # the measured extent the fingers close across


@dataclass(frozen=True)
class _Plan:
    strategy: str
    approach: np.ndarray
    closing: np.ndarray
    width: float
    point: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _up_vector(pose: Pose6D, base: StaticTransform | None) -> np.ndarray:
    if base is not None and pose.frame_id == base.child:
        return base.inverse().vector((0.0, 0.0, 1.0))  # base +z, in camera coordinates
    return np.array([0.0, -1.0, 0.0])  # a level camera: up is -y of the optical frame


def _plans(pose: Pose6D, up: np.ndarray, config: GraspConfig) -> list[_Plan]:
    """Every strategy for this object, the one its shape suggests first."""
    axes = quaternion_to_rotation(pose.orientation)
    extents = np.asarray(pose.extents, float)
    centre = np.asarray(pose.position, float)
    method = pose.centre.method if pose.centre is not None else "surface_centroid"
    solid = method != "surface_centroid"
    radius = pose.centre.radius if pose.centre is not None else 0.0
    height = float(np.max(np.abs(axes.T @ up) * extents))
    tilt = math.degrees(math.acos(min(1.0, abs(float(axes[:, 0] @ up)))))
    # side: horizontally from the camera, closing across the middle extent (an upright
    # object's width) or the fitted diameter
    view = _unit(centre - up * float(centre @ up))
    side_width = 2 * radius if method in _ROUND and radius > 0 else float(extents[1])
    side_point = centre if solid else centre + view * side_width / 2
    sides = [view]
    if method in _ROUND:  # a round solid's width is the same from the left and the right
        across = _unit(np.cross(up, view))
        sides += [across, -across]
    side = [_Plan("side", a, _unit(np.cross(up, a)), side_width, side_point) for a in sides]
    # top-down: closing across the narrower horizontal principal axis; the minor axis of a
    # visible surface is its depth relief, not a width, so it only stands in when no other
    # is horizontal (then the object is taken as round: its middle extent)
    candidates = []
    for i in (0, 1):
        axis = axes[:, i] - up * float(axes[:, i] @ up)
        if np.linalg.norm(axis) > 0.5:
            candidates.append((float(extents[i]), _unit(axis)))
    if not candidates:
        axis = axes[:, 2] - up * float(axes[:, 2] @ up)
        candidates.append((float(extents[1]), _unit(axis)))
    width, closing = min(candidates, key=lambda c: c[0])
    if method in _ROUND and radius > 0:
        width = 2 * radius
    top = centre + up * height / 2 if solid else centre
    down = min(config.finger_depth, height / 2)
    top_down = _Plan("top_down", -up, closing, width, top - up * down)
    upright = tilt <= config.upright_tolerance_deg
    return [*side, top_down] if upright else [top_down, *side]


def _rotation(plan: _Plan) -> np.ndarray:
    return np.column_stack([np.cross(plan.closing, plan.approach), plan.closing, plan.approach])


def _too_wide(plan: _Plan, config: GraspConfig) -> bool:
    opening = plan.width + config.clearance
    return opening > config.max_opening or plan.width < config.min_opening


def _gripper(plan: _Plan, config: GraspConfig) -> Gripper:
    return Gripper(
        min(plan.width + config.clearance, config.max_opening),
        config.finger_width,
        config.finger_thickness,
        config.finger_length,
        config.pre_grasp_distance,
    )


def _fit_in_scene(
    plan: _Plan, scene: GraspScene, up: np.ndarray, config: GraspConfig
) -> tuple[_Plan | None, list[Collision]]:
    """The plan lifted off the support where it must be, or None with what it would hit."""
    rotation, gripper = _rotation(plan), _gripper(plan, config)
    above = support_clearance(scene, plan.point, rotation, gripper)
    lift = config.support_margin - above
    if lift > 0:  # the fingers would go into the support: raise them while they still grip
        reach = config.finger_width if plan.strategy == "side" else config.finger_length
        grip = min(scene.object_top, config.support_margin + reach) - config.support_margin
        if grip < config.min_grip:
            corners = finger_corners(plan.point, rotation, gripper)
            where = corners[int(np.argmin(scene.height(corners)))]
            below = Collision(
                SUPPORT,
                None,
                (float(where[0]), float(where[1]), float(where[2])),
                above,
                "fingertips",
            )
            return None, [below]
        plan = _Plan(plan.strategy, plan.approach, plan.closing, plan.width, plan.point + up * lift)
    hits = collisions(scene, plan.point, rotation, gripper, plan.width, config.min_obstacle_points)
    return (None, hits) if hits else (plan, [])


def _grasp(plan: _Plan, pose: Pose6D, config: GraspConfig) -> Grasp:
    orientation = rotation_to_quaternion(_rotation(plan))
    at = (float(plan.point[0]), float(plan.point[1]), float(plan.point[2]))
    back = plan.point - plan.approach * config.pre_grasp_distance
    return Grasp(
        pose=Pose6D(at, orientation, pose.frame_id, extents=pose.extents),
        pre_grasp=Pose6D(
            (float(back[0]), float(back[1]), float(back[2])), orientation, pose.frame_id
        ),
        approach=(float(plan.approach[0]), float(plan.approach[1]), float(plan.approach[2])),
        width=round(min(plan.width + config.clearance, config.max_opening), 4),
        strategy=plan.strategy,
        object_width=round(plan.width, 4),
    )


def _blocked(
    tried: list[tuple[_Plan, list[Collision]]], evidence: dict[str, Any], config: GraspConfig
) -> SkillFailure:
    blocking = next(hits for _, hits in tried if hits)  # what blocks the natural grasp first
    first = blocking[0]
    room = (
        (
            f"the fingers would reach {-first.clearance_m * 1000:.0f} mm below it"
            if first.clearance_m < 0
            else f"the fingers stay {first.clearance_m * 1000:.0f} mm above it, need "
            f"{config.support_margin * 1000:.0f} mm"
        )
        if first.what == SUPPORT
        else f"{first.clearance_m * 1000:.0f} mm beside the object, a finger needs "
        f"{(config.clearance / 2 + config.finger_thickness) * 1000:.0f} mm"
    )
    strategies = ", ".join(dict.fromkeys(p.strategy.replace("_", "-") for p, _ in tried))
    return SkillFailure(
        FailureCode.GRASP_INFEASIBLE,
        f"every grasp ({strategies}) would hit the {first.what}: {room}",
        {
            **evidence,
            "obstacles": [c.to_json() for c in blocking],
            "tried": [
                {
                    "strategy": p.strategy,
                    "approach": [round(float(v), 4) for v in p.approach],
                    "obstacles": [h.to_json() for h in hs],
                }
                for p, hs in tried
            ],
        },
        (
            Hint.move_camera(
                "better_view", f"look from another side: the {first.what} may leave room there"
            ),
            Hint.advice(f"move the {first.what} away from the object, or the object from it"),
        ),
    )


def propose_grasp(
    pose: Pose6D,
    config: GraspConfig,
    base: StaticTransform | None = None,
    scene: GraspScene | None = None,
) -> Grasp | SkillFailure:
    """A grasp for an object at ``pose`` with ``pose.extents`` (major, middle, minor).

    scene: what the gripper may hit (None: not checked, nor when ``config.check_scene``
    is off).
    """
    axes = quaternion_to_rotation(pose.orientation)
    extents = np.asarray(pose.extents, float)
    centre = np.asarray(pose.position, float)
    up = _unit(_up_vector(pose, base))
    tilt = math.degrees(math.acos(min(1.0, abs(float(axes[:, 0] @ up)))))
    evidence: dict[str, Any] = {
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
    plans = _plans(pose, up, config)
    fitting = [p for p in plans if not _too_wide(p, config)]
    if not fitting:
        first = plans[0]
        opening = first.width + config.clearance
        return SkillFailure(
            FailureCode.GRASP_INFEASIBLE,
            f"a {first.strategy.replace('_', '-')} grasp needs {opening * 100:.1f} cm but the "
            f"gripper opens {config.max_opening * 100:.1f} cm",
            {**evidence, "needed_opening": round(opening, 4), "strategy": first.strategy},
            (
                Hint.fix_setup("", "use a wider gripper or a two-handed grasp"),
                Hint.advice("push the object to turn its narrow side"),
            ),
        )
    if scene is None or not config.check_scene:
        return _grasp(fitting[0], pose, config)
    tried: list[tuple[_Plan, list[Collision]]] = []
    for plan in fitting:
        placed, hits = _fit_in_scene(plan, scene, up, config)
        if placed is not None:
            return _grasp(placed, pose, config)
        tried.append((plan, hits))
    return _blocked(tried, evidence, config)


SAME_OBJECT_IOU = 0.5  # a detection overlapping the target this much is the target itself


def grasp_scene(
    frame: Frame, located: Localization, config: GraspConfig, base: StaticTransform | None
) -> GraspScene | None:
    """The support under the located object and what stands near it (None: not checked).

    The other things the find saw name the obstacles in their boxes; up is the base
    frame's +z when a camera transform is known (else the support must be horizontal
    to a level camera, within 45 degrees).
    """
    if not config.check_scene or frame.depth is None or frame.intrinsics is None:
        return None
    pose = located.pose
    neighbours: list[tuple[str, tuple[float, float, float, float]]] = []
    seen = located.seen
    if seen is not None and len(seen):
        target = np.asarray([located.target.bbox], np.float32)
        overlap = box_iou(target, seen.xyxy)[0]
        for i in np.flatnonzero(overlap < SAME_OBJECT_IOU):
            x1, y1, x2, y2 = (float(v) for v in seen.xyxy[i])
            neighbours.append((seen.labels[i], (x1, y1, x2, y2)))
    up = None
    if base is not None and pose.frame_id == base.child:
        up = _unit(_up_vector(pose, base))
    reach = (
        0.5 * max(pose.extents)
        + config.finger_length
        + config.finger_thickness
        + config.pre_grasp_distance
    )
    return scene_around(frame, located.target.mask, pose.position, reach, neighbours, up=up)
