"""The JSON edge: typed results → the DESIGN.md JSON shapes (and nowhere else dicts).

:func:`envelope` is the one builder of the object every face answers with
(docs/contract.md): ``{"ok", "skill", "result" | "failure", "timing_ms",
"contract_version", ...}`` for a skill run, a tree run (:func:`tree_envelope`),
``vlaskills plugins``/``models``, a usage error, an MCP tool call and a ROS
action's ``result_json``. Faces reach it through :mod:`vlaskills.serving`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .failures import SkillFailure
from .skills.localize_pose import Localization
from .skills.propose_grasp import Grasp
from .skills.registry import GraspPlan, Outcome, VerifiedObject
from .skills.results import FindResult, FoundObject
from .skills.verify_object import Verification
from .types import Pose6D, TextMatch

if TYPE_CHECKING:  # py_trees loads only when a tree runs
    from .tree.runner import TreeOutcome

__all__ = [
    "CONTRACT_VERSION",
    "envelope",
    "found_to_json",
    "outcome_to_json",
    "pose_to_json",
    "tree_envelope",
    "tree_outcome_to_json",
]


def _r(value: float, digits: int = 4) -> float:
    return round(float(value), digits)


def pose_to_json(pose: Pose6D) -> dict[str, Any]:
    return {
        "position": [_r(v) for v in pose.position],
        "orientation": [_r(v, 5) for v in pose.orientation],
        "frame_id": pose.frame_id,
        "extents": [_r(v) for v in pose.extents],
        "valid_depth_fraction": _r(pose.valid_depth_fraction, 3),
        "points_used": pose.points_used,
        "residual": _r(pose.residual, 5),
        **{key: _r(value) for key, value in pose.quality.items()},
        **_centre_to_json(pose),
    }


def _centre_to_json(pose: Pose6D) -> dict[str, Any]:
    """Which point ``position`` is (added in contract v2: absent when not said)."""
    c = pose.centre
    if c is None:
        return {}
    fit: dict[str, Any] = {"shape": c.shape, "source": c.source}
    if c.shape:
        fit.update(radius_m=_r(c.radius), rms_m=_r(c.rms, 5), share=_r(c.share, 3))
    if c.fallback:
        fit["fallback"] = c.fallback
    return {
        "centre": c.method,
        "surface_centroid": [_r(v) for v in c.surface_centroid],
        "centre_fit": fit,
    }


def found_to_json(found: FoundObject) -> dict[str, Any]:
    centroid = found.mask_centroid
    out: dict[str, Any] = {
        "bbox": [_r(v, 1) for v in found.bbox],
        "score": _r(found.score, 3),
        "label": found.label,
        "query": found.query,
        "mask_area": found.mask_area,
        "mask_centroid": None if centroid is None else [_r(v, 1) for v in centroid],
        "mask_source": found.mask_source,
    }
    if found.pose is not None:
        out["pose"] = pose_to_json(found.pose)
    return out


def _match_to_json(match: TextMatch) -> dict[str, Any]:
    return {"label": match.label, "similarity": _r(match.similarity, 3), "method": match.method}


def find_result_to_json(result: FindResult) -> dict[str, Any]:
    out: dict[str, Any] = {
        "query": result.query,
        "target": found_to_json(result.target),
        "candidates": [found_to_json(c) for c in result.candidates],
        "label_matches": [_match_to_json(m) for m in result.label_matches],
        "frame": {
            "frame_id": result.frame_id,
            "stamp": round(result.stamp, 6),  # seconds, as contract v1 gave it
            "stamp_ns": result.stamp_ns,
            "source": result.source,
        },
    }
    if result.pose_failure is not None:
        out["pose_failure"] = result.pose_failure.to_json()
    if result.grounding is not None:
        g = result.grounding
        p = g.parsed
        out["grounding"] = {
            "noun": p.noun,
            "colours": list(p.colours),
            "selector": {
                "superlative": p.superlative,
                "ordinal": p.ordinal,
                "ordinal_from": p.ordinal_from,
                "position": p.position,
                "size": p.size,
            },
            "relation": None
            if p.relation is None
            else {"kind": p.relation.kind, "reference": p.relation.reference},
            "steps": list(g.steps),
            "unevaluated": list(g.unevaluated),
            "ignored_words": list(p.ignored),
        }
    return out


def verification_to_json(v: Verification) -> dict[str, Any]:
    return {
        "description": v.description,
        "passed": v.passed,
        "probability": _r(v.probability),
        "margin": _r(v.margin),
        "scores": {prompt: _r(score) for prompt, score in v.scores},
        "verifier": v.verifier,
    }


def grasp_to_json(g: Grasp) -> dict[str, Any]:
    return {
        "strategy": g.strategy,
        "pose": pose_to_json(g.pose),
        "pre_grasp": pose_to_json(g.pre_grasp),
        "approach": [_r(v) for v in g.approach],
        "width": _r(g.width),
        "object_width": _r(g.object_width),
    }


def outcome_to_json(outcome: Outcome | Verification) -> dict[str, Any]:
    """Any skill result as its DESIGN.md JSON object (failures: use SkillFailure.to_json)."""
    if isinstance(outcome, FindResult):
        return find_result_to_json(outcome)
    if isinstance(outcome, Localization):
        out = {"target": found_to_json(outcome.target), "pose": pose_to_json(outcome.pose)}
        if outcome.pose_in_base is not None:
            out["pose_in_base"] = pose_to_json(outcome.pose_in_base)
        return out
    if isinstance(outcome, VerifiedObject):
        return {
            "target": found_to_json(outcome.target),
            "verification": verification_to_json(outcome.verification),
        }
    if isinstance(outcome, Verification):
        return verification_to_json(outcome)
    if isinstance(outcome, GraspPlan):
        plan = outcome_to_json(outcome.localization)
        plan["grasp"] = grasp_to_json(outcome.grasp)
        if outcome.grasp_in_base is not None:
            plan["grasp_in_base"] = grasp_to_json(outcome.grasp_in_base)
        return plan
    raise TypeError(f"no JSON form for {type(outcome).__name__}")


def tree_outcome_to_json(outcome: TreeOutcome) -> dict[str, Any]:
    """``run_tree``'s answer (CLI and MCP alike): status, each blackboard output in its
    skill's JSON shape, the behaviours' feedback, and the candidates the find saw."""
    outputs = dict(outcome.outputs)
    found = outputs.pop("find_result", None)  # its target is `target`: say it once
    if "localization" in outputs:
        outputs.pop("target", None)  # the localization holds the target
    out: dict[str, Any] = {
        "tree": outcome.tree,
        "status": outcome.status,
        "ticks": outcome.ticks,
        "elapsed_ms": outcome.elapsed_ms,
        "outputs": {key: _output_to_json(value) for key, value in outputs.items()},
        "feedback": [{"node": n, "message": m} for n, m in outcome.feedback if m],
    }
    if found is not None:
        out["candidates"] = [c.evidence() for c in found.candidates]
    return out


def _output_to_json(value: Any) -> Any:
    if isinstance(value, FoundObject):
        return found_to_json(value)
    if isinstance(value, Grasp):
        return grasp_to_json(value)
    return outcome_to_json(value)


# v1: hints were strings, frame stamps float seconds; v2: hints are objects
# ({action, args, text, kind}), stamps are integer nanoseconds (frame.stamp_ns)
CONTRACT_VERSION = 2


def envelope(
    skill: str,
    outcome: Outcome | None = None,
    timing_ms: Mapping[str, float] | None = None,
    *,
    result: Mapping[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The envelope of ``skill``'s answer.

    ``outcome`` is a skill result (its JSON becomes ``result``) or a
    :class:`SkillFailure` (``ok`` false); without one, ``result`` is the
    ready JSON of a success. With a failure, ``result`` is kept alongside it.
    ``extra`` keys follow the standard ones.
    """
    failure = outcome if isinstance(outcome, SkillFailure) else None
    if outcome is not None and failure is None:
        result = outcome_to_json(outcome)
    if failure is None and result is None:
        raise ValueError("envelope: expected an outcome or a result, got neither")
    out: dict[str, Any] = {"ok": failure is None, "skill": skill}
    if result is not None:
        out["result"] = dict(result)
    if failure is not None:
        out["failure"] = failure.to_json()
    if timing_ms is not None:
        out["timing_ms"] = dict(timing_ms)
    out["contract_version"] = CONTRACT_VERSION
    out.update(extra)
    return out


def tree_envelope(outcome: TreeOutcome, **extra: Any) -> dict[str, Any]:
    """A tree run's envelope (CLI and MCP alike): the tree's outcome as ``result`` and,
    when it failed, the failing leaf's failure."""
    return envelope("run_tree", outcome.failure, result=tree_outcome_to_json(outcome), **extra)
