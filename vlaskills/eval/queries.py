"""Queries with known answers for a labelled scene: the grounding oracle.

The expected answer of each query follows from the ground truth alone (labels,
confirmed colours, visible boxes, true 3D centres), never from running the code
under test, with these readings:

- "the X" names one object: one X in view is the answer; several are AMBIGUOUS;
  none is NOT_FOUND. "any X" accepts every X.
- colours filter first ("the red cup"); relations keep the Xs for which the
  relation holds against the (unique) reference: "left of"/"right of" compare
  the visible boxes' centres in the image, "in front of"/"behind" the depth of
  the true centres; superlatives rank by true distance ("nearest") or by the
  image ("leftmost", "on the left").
- a grasp ("propose_grasp") of an object whose narrowest horizontal width
  leaves no room in the gripper is GRASP_INFEASIBLE (the default gripper:
  ``GRASP_OPENING_M`` with ``GRASP_CLEARANCE_M``).

A query whose answer would hinge on a near tie (centres closer than
``IMAGE_MARGIN_PX`` or ``DEPTH_MARGIN_M``, a width within ``GRASP_MARGIN_M`` of
the gripper's limit, an object whose colour the namer did not confirm) is not
asked: it would measure the tie, not the skill.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..perception.geometry import quaternion_to_rotation
from .cases import Category, ObjectTruth, QueryCase

__all__ = ["DEPTH_MARGIN_M", "IMAGE_MARGIN_PX", "generate_queries", "narrowest_width"]

IMAGE_MARGIN_PX = 20.0  # left/right decisions need the centres this far apart
DEPTH_MARGIN_M = 0.08  # near/far decisions need the true centres this far apart
GRASP_OPENING_M = 0.085  # the default GraspConfig: max_opening
GRASP_CLEARANCE_M = 0.01  # and clearance
GRASP_MARGIN_M = 0.01  # widths this close to the limit are not asked about
_NOT_FOUND, _AMBIGUOUS, _INFEASIBLE = ("NOT_FOUND",), ("AMBIGUOUS",), ("GRASP_INFEASIBLE",)
_ALL_COLOURS = ("red", "green", "blue", "yellow", "black", "purple", "pink", "gray", "brown")


def _the(query: str, matching: Sequence[ObjectTruth], kind: str) -> QueryCase:
    """The answer for a definite description that ``matching`` objects satisfy."""
    if not matching:
        return QueryCase(query, failures=_NOT_FOUND, kind=kind)
    if len(matching) > 1:
        return QueryCase(query, failures=_AMBIGUOUS, kind=kind)
    return QueryCase(query, targets=(matching[0].id,), kind=kind)


def _depth(o: ObjectTruth) -> float:
    assert o.pose is not None
    return float(o.pose.position[2])


def narrowest_width(obj: ObjectTruth, up: np.ndarray) -> float | None:
    """The object's narrowest width (metres) across a horizontal direction (``up``: (3,))."""
    if obj.pose is None:
        return None
    dims = np.asarray(obj.pose.dimensions)
    if obj.pose.shape in ("sphere", "cylinder"):
        return float(dims[0])
    axes = quaternion_to_rotation(obj.pose.orientation)
    widths = []
    for angle in np.linspace(0, np.pi, 90, endpoint=False):
        a = np.cross(up, [1.0, 0.0, 0.0])
        a /= np.linalg.norm(a)
        b = np.cross(up, a)
        direction = np.cos(angle) * a + np.sin(angle) * b
        widths.append(float(np.abs(direction @ axes) @ dims))  # the box's extent along it
    return min(widths)


def _left_of(o: ObjectTruth, ref: ObjectTruth) -> float:
    """Positive when ``o`` is left of ``ref`` (pixels between the box centres)."""
    return ref.centre_uv[0] - o.centre_uv[0]


def _right_of(o: ObjectTruth, ref: ObjectTruth) -> float:
    return o.centre_uv[0] - ref.centre_uv[0]


def _behind(o: ObjectTruth, ref: ObjectTruth) -> float:
    """Positive when ``o`` is behind ``ref`` (metres between the true centres' depths)."""
    return _depth(o) - _depth(ref)


def _in_front_of(o: ObjectTruth, ref: ObjectTruth) -> float:
    return _depth(ref) - _depth(o)


def _colour_cases(noun: str, group: list[ObjectTruth]) -> list[QueryCase]:
    colours = sorted({o.colour for o in group if o.colour})
    cases = [
        _the(f"the {c} {noun}", [o for o in group if o.colour == c], "colour") for c in colours
    ]
    absent = [c for c in _ALL_COLOURS if c not in colours]
    cases += [
        QueryCase(f"the {c} {noun}", failures=_NOT_FOUND, kind="absent_colour") for c in absent[:2]
    ]
    return cases


def _relation_cases(
    noun: str, group: list[ObjectTruth], by_noun: dict[str, list[ObjectTruth]], coloured: bool
) -> list[QueryCase]:
    cases = []
    for ref_noun, refs in by_noun.items():
        if ref_noun == noun or len(refs) != 1:
            continue
        ref = refs[0]
        tests: dict[str, tuple[Callable[[ObjectTruth, ObjectTruth], float], float]] = {
            "left of": (_left_of, IMAGE_MARGIN_PX),
            "right of": (_right_of, IMAGE_MARGIN_PX),
            "behind": (_behind, DEPTH_MARGIN_M),
            "in front of": (_in_front_of, DEPTH_MARGIN_M),
        }
        for phrase, (signed, margin) in tests.items():
            subjects = group
            if coloured and group[0].colour:
                subjects = [o for o in group if o.colour == group[0].colour]
            if any(abs(signed(o, ref)) < margin for o in subjects):
                continue  # a near tie: not asked
            words = f"{subjects[0].colour} {noun}" if subjects is not group else noun
            holding = [o for o in subjects if signed(o, ref) > 0]
            cases.append(_the(f"the {words} {phrase} the {ref_noun}", holding, "relation"))
    return cases


def _superlative_cases(noun: str, group: list[ObjectTruth]) -> list[QueryCase]:
    if len(group) < 2:
        return []
    rankings: dict[str, tuple[Callable[[ObjectTruth], float], float]] = {
        "the nearest": (lambda o: float(o.distance or 0.0), DEPTH_MARGIN_M),
        "the farthest": (lambda o: -float(o.distance or 0.0), DEPTH_MARGIN_M),
        "the leftmost": (lambda o: o.centre_uv[0], IMAGE_MARGIN_PX),
        "the rightmost": (lambda o: -o.centre_uv[0], IMAGE_MARGIN_PX),
    }
    cases = []
    for words, (key, margin) in rankings.items():
        ranked = sorted(group, key=key)
        if key(ranked[1]) - key(ranked[0]) >= margin:
            cases.append(QueryCase(f"{words} {noun}", targets=(ranked[0].id,), kind="superlative"))
    left = sorted(group, key=lambda o: o.centre_uv[0])
    if left[1].centre_uv[0] - left[0].centre_uv[0] >= IMAGE_MARGIN_PX:
        cases.append(QueryCase(f"the {noun} on the left", targets=(left[0].id,), kind="position"))
    return cases


def _grasp_cases(by_noun: dict[str, list[ObjectTruth]], up: np.ndarray) -> list[QueryCase]:
    cases = []
    limit = GRASP_OPENING_M - GRASP_CLEARANCE_M
    for noun, group in by_noun.items():
        if len(group) != 1 or (width := narrowest_width(group[0], up)) is None:
            continue
        if width <= limit - GRASP_MARGIN_M:
            cases.append(
                QueryCase(f"the {noun}", (group[0].id,), skill="propose_grasp", kind="grasp")
            )
        elif width >= limit + GRASP_MARGIN_M:
            cases.append(
                QueryCase(f"the {noun}", failures=_INFEASIBLE, skill="propose_grasp", kind="grasp")
            )
    return cases


def generate_queries(
    objects: Sequence[ObjectTruth],
    categories: Sequence[Category],
    rng: np.random.Generator,
    budget: int,
    up: np.ndarray | None = None,
) -> list[QueryCase]:
    """At most ``budget`` queries, spread over the kinds round-robin (deterministic in rng).

    up: (3,) the world's up direction in the camera frame, for grasp widths (default:
    the optical frame's -y, a level camera).
    """
    up = np.array([0.0, -1.0, 0.0]) if up is None else np.asarray(up, float)
    by_noun: dict[str, list[ObjectTruth]] = {}
    for o in objects:
        by_noun.setdefault(o.label, []).append(o)
    kinds: dict[str, list[QueryCase]] = {}
    for noun, group in by_noun.items():
        kinds.setdefault("plain", []).append(_the(f"the {noun}", group, "plain"))
        if len(group) > 1:
            ids = tuple(o.id for o in group)
            kinds.setdefault("any", []).append(QueryCase(f"any {noun}", ids, kind="any"))
        if all(o.colour for o in group):  # every candidate's colour is confirmed
            kinds.setdefault("colour", []).extend(_colour_cases(noun, group))
            coloured = bool(rng.random() < 0.5)
            kinds.setdefault("relation", []).extend(_relation_cases(noun, group, by_noun, coloured))
        kinds.setdefault("superlative", []).extend(_superlative_cases(noun, group))
    absent = [c.name for c in categories if c.name not in by_noun]
    kinds["absent"] = [QueryCase(f"the {n}", failures=_NOT_FOUND, kind="absent") for n in absent]
    kinds["grasp"] = _grasp_cases(by_noun, up)
    pools = {k: [v[i] for i in rng.permutation(len(v))] for k, v in kinds.items() if v}
    chosen: list[QueryCase] = []
    seen: set[tuple[str, str]] = set()
    while len(chosen) < budget and any(pools.values()):
        for pool in pools.values():
            if pool and len(chosen) < budget:
                case = pool.pop()
                if (case.query, case.skill) not in seen:
                    seen.add((case.query, case.skill))
                    chosen.append(case)
    return chosen
