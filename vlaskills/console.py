"""Human-readable output of skill results for the terminal (``--json`` is the machine's)."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["print_failure", "print_outcome"]


def print_failure(failure: Any) -> None:
    """A failure for a person, on stderr: ``CODE: message`` and one line per hint."""
    print(f"{failure.code}: {failure.message}", file=sys.stderr)
    from .hints import render_cli  # "relax ...: --set detection.score_threshold=0.25"

    for hint in failure.hints:
        print(f"  hint: {render_cli(hint)}", file=sys.stderr)


def print_outcome(outcome: Any) -> None:
    from .skills.localize_pose import Localization
    from .skills.registry import GraspPlan, VerifiedObject

    if isinstance(outcome, GraspPlan):
        g = outcome.grasp
        print_target(outcome.localization.target, outcome.localization.pose)
        print(
            f"  grasp: {g.strategy}, open {g.width * 100:.1f} cm, approach "
            f"[{', '.join(f'{v:.2f}' for v in g.approach)}], at "
            f"[{', '.join(f'{v:.3f}' for v in g.pose.position)}] m"
        )
    elif isinstance(outcome, Localization):
        print_target(outcome.target, outcome.pose)
    elif isinstance(outcome, VerifiedObject):
        print_verification(outcome)
    else:
        print_found(outcome)


def print_verification(outcome: Any) -> None:
    v, target = outcome.verification, outcome.target
    x1, y1, x2, y2 = target.bbox
    print(
        f"verified '{v.description}' on {target.label} at [{x1:.0f}, {y1:.0f}, {x2:.0f}, "
        f"{y2:.0f}]: {v.probability:.2f}, margin {v.margin:.2f} ({v.verifier})"
    )
    for check in v.checks:
        against = f" over '{check.against}'" if check.against else ", nothing else seen"
        print(
            f"  {check.words}: {check.probability:.2f}, margin {check.margin:.2f}{against} "
            f"({check.verifier})"
        )
    if not v.checks:  # a Verification from elsewhere: its scores are all there is
        alternative = v.best_alternative
        if alternative is not None:
            print(f"  best alternative: '{alternative[0]}' {alternative[1]:.2f}")


def print_target(target: Any, pose: Any) -> None:
    x1, y1, x2, y2 = target.bbox
    print(f"{target.label} {target.score:.2f} at [{x1:.0f}, {y1:.0f}, {x2:.0f}, {y2:.0f}]")
    print(
        f"  position: [{', '.join(f'{v:.3f}' for v in pose.position)}] m in {pose.frame_id}; "
        f"extents [{', '.join(f'{e:.3f}' for e in pose.extents)}] m"
    )
    print(
        f"  orientation (xyzw): [{', '.join(f'{q:.3f}' for q in pose.orientation)}]; "
        f"valid depth {pose.valid_depth_fraction:.0%}, {pose.points_used} points"
    )


def print_found(result: Any) -> None:
    target = result.target
    x1, y1, x2, y2 = target.bbox
    how = ", ".join(f"{m.label} ({m.method} {m.similarity:.2f})" for m in result.label_matches)
    print(
        f"found {target.label} {target.score:.2f} at [{x1:.0f}, {y1:.0f}, {x2:.0f}, {y2:.0f}]"
        + (f"  (query '{result.query}' → {how})" if how else "")
    )
    centroid = target.mask_centroid
    if centroid:
        print(
            f"  mask: {target.mask_area} px from {target.mask_source}, "
            f"centroid ({centroid[0]:.1f}, {centroid[1]:.1f})"
        )
    if target.pose is not None:
        p = target.pose
        print(
            f"  position: [{p.position[0]:.3f}, {p.position[1]:.3f}, {p.position[2]:.3f}] m "
            f"in {p.frame_id}; extents [{', '.join(f'{e:.3f}' for e in p.extents)}] m"
        )
        print(
            f"  orientation (xyzw): [{', '.join(f'{q:.3f}' for q in p.orientation)}]; "
            f"valid depth {p.valid_depth_fraction:.0%}, {p.points_used} points"
        )
    elif result.pose_failure is not None:
        print(f"  no pose: {result.pose_failure.code}: {result.pose_failure.message}")
    for other in result.candidates[1:]:
        box = ", ".join(f"{v:.0f}" for v in other.bbox)
        print(f"  also: {other.label} {other.score:.2f} at [{box}]")
