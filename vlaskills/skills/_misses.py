"""What a miss says: the evidence of what was seen, the failure, and hints that never
steer a planner to another object than the one asked for.

Private to the skills. "relax the threshold" only for a label the query means;
anything else in view is a marked substitute, ordered by meaning; nothing that
is not in view is named.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..config import Config
from ..failures import FailureCode, SkillFailure
from ..perception.query_parser import parse_query
from ..types import Detections, TextMatch

if TYPE_CHECKING:
    from ..perception_plugins.text_matcher import LabelLookup
    from ._detection import Detected

__all__ = [
    "ambiguous_failure",
    "is_tie",
    "miss_failure",
    "no_label_failure",
    "seen_evidence",
    "sense_ambiguity",
]


def is_tie(scores: np.ndarray | list[float], config: Config) -> bool:
    """Two or more candidates whose best two scores are within the ambiguity margin."""
    return len(scores) > 1 and scores[0] - scores[1] < config.grounding.ambiguity_margin


def ambiguous_failure(query: str, noun: str, candidates: list[dict[str, object]]) -> SkillFailure:
    """AMBIGUOUS: "the X" but several X match about equally well."""
    return SkillFailure(
        FailureCode.AMBIGUOUS,
        f"{len(candidates)} objects match '{query}'; say which one",
        {"candidates": candidates},
        (
            f"try query 'the {noun} on the left'",
            f"try query 'the nearest {noun}'",
            f"try query 'any {noun}'",
        ),
    )


def seen_evidence(seen: Detections, limit: int = 8) -> list[dict[str, object]]:
    """What the detector saw, for a failure's evidence (best first).

    With a fused detector each entry also says what each member scored it
    (``seen_by``), and a detection from the zoom pass says so (``zoomed``).
    """
    by_member = seen.data.get("member_scores")
    zoom = seen.data.get("zoom")
    out: list[dict[str, object]] = []
    for i in range(min(len(seen), limit)):
        entry: dict[str, object] = {
            "label": seen.labels[i],
            "score": round(float(seen.scores[i]), 3),
            "bbox": [round(float(v), 1) for v in seen.xyxy[i]],
        }
        if by_member is not None and by_member[i]:
            entry["seen_by"] = dict(by_member[i])
        if zoom is not None and zoom[i] is not None:
            entry["zoomed"] = True
        out.append(entry)
    return out


def _seen_summary(seen: Detections) -> str:
    if len(seen) == 0:
        return "nothing"
    return ", ".join(f"{seen.labels[i]} {seen.scores[i]:.2f}" for i in range(min(len(seen), 4)))


def _weak_labels(matches: tuple[TextMatch, ...]) -> list[str]:
    return [m.label for m in matches if m.is_weak]


def _try_hints(
    query: str,
    seen: Detections,
    matches: tuple[TextMatch, ...] = (),
    lookup: LabelLookup | None = None,
    limit: int = 3,
) -> list[str]:
    """Substitutes and confirmations for what is in view; never a label that is not.

    A substitute is a different object than the query names, and says so:
    related labels (siblings, cousins) first, closest in meaning first, then the
    other labels in view by score. A weak (more general) label in view is a
    candidate to confirm, not a substitute. Labels the query means are not here.
    """
    in_view = set(seen.labels)
    weak = [label for label in _weak_labels(matches) if label in in_view]
    others = _substitutes(seen, matches, lookup)
    hints = [
        f"confirm: '{label.lower()}' is in view and is more general than '{query}'; "
        f"verify it is '{query}' before using it (verify_object)"
        for label in weak
    ]
    hints += [
        f"substitute: '{label.lower()}' is in view (a different object than '{query}'); "
        f"only if that will do, try query '{label.lower()}'"
        for label in others[:limit]
    ]
    return hints


def _substitutes(
    seen: Detections, matches: tuple[TextMatch, ...], lookup: LabelLookup | None
) -> list[str]:
    """Labels in view that are different objects: related ones first, closest in meaning
    first (ties by score); then the others in view, best score first."""
    in_view = list(dict.fromkeys(seen.labels))  # best score first
    excluded = {m.label for m in matches}
    steps = {r.label: r.steps for r in lookup.related} if lookup else {}
    others = [label for label in in_view if label not in excluded]
    others.sort(key=lambda label: (label not in steps, steps.get(label, 0)))  # stable: score
    return others


def _substitute_evidence(
    seen: Detections, matches: tuple[TextMatch, ...], lookup: LabelLookup | None, limit: int = 3
) -> list[dict[str, object]]:
    """The best detection of each substitute the hints name (a different object)."""
    rows = []
    for label in _substitutes(seen, matches, lookup)[:limit]:
        best = seen[np.array([x == label for x in seen.labels], dtype=bool)]
        row = seen_evidence(best, 1)[0]
        rows.append({**row, "substitute": True})
    return rows


def _label_evidence(matches: tuple[TextMatch, ...]) -> list[dict[str, object]]:
    return [
        {"label": m.label, "similarity": round(m.similarity, 3), "method": m.method}
        | ({"needs_confirmation": True} if m.is_weak else {})
        for m in matches
    ]


def _weak_evidence(seen: Detections, matches: tuple[TextMatch, ...]) -> list[dict[str, object]]:
    """Detections of more general labels: candidates that need confirmation."""
    weak = set(_weak_labels(matches))
    keep = np.array([label in weak for label in seen.labels], dtype=bool)
    return [{**c, "needs_confirmation": True} for c in seen_evidence(seen[keep])]


def no_label_failure(
    query: str,
    vocabulary: tuple[str, ...],
    seen: Detections,
    lookup: LabelLookup | None = None,
    weak: tuple[TextMatch, ...] = (),
) -> SkillFailure:
    """NOT_FOUND: no label of the detector names ``query`` nor a kind of it.

    ``weak``: more general labels ("kitten" → Cat); what of them is in view is
    evidence that needs confirmation, never a substitute.
    """
    evidence: dict[str, object] = {
        "candidates": seen_evidence(seen),
        "vocabulary": list(vocabulary),
    }
    message = f"the detector has no label for '{query}'; saw: {_seen_summary(seen)}"
    if weak:
        evidence["labels"] = _label_evidence(weak)
    if weak_seen := _weak_evidence(seen, weak):
        evidence["weak_candidates"] = weak_seen
        message += f"; {weak_seen[0]['label']} is more general and needs confirmation"
    if substitutes := _substitute_evidence(seen, weak, lookup):
        evidence["substitutes"] = substitutes
    return SkillFailure(
        FailureCode.NOT_FOUND,
        message,
        evidence=evidence,
        hints=(
            *_try_hints(query, seen, weak, lookup),
            "select an open-vocabulary detector backend (e.g. grounding_dino_onnx)",
        ),
    )


def sense_ambiguity(query: str, detected: Detected) -> SkillFailure | None:
    """AMBIGUOUS when the query's word names different labels and more than one is in view.

    "bike" with a bicycle and a motorcycle in view: the planner must say which.
    With only one meaning in view, that one is the answer.
    """
    lookup = detected.lookup
    if lookup is None or not lookup.ambiguous:
        return None
    strong = detected.strong
    in_view = [group for group in lookup.ambiguous if set(group) & set(strong.labels)]
    if len(in_view) < 2:
        return None
    candidates = [{**c, "sense": lookup.senses.get(str(c["label"]))} for c in seen_evidence(strong)]
    shown = set(strong.labels)
    meanings = [next(label for label in group if label in shown).lower() for group in in_view]
    return SkillFailure(
        FailureCode.AMBIGUOUS,
        f"'{query}' can mean {' or '.join(repr(m) for m in meanings)}, and each is in view; "
        "say which",
        {"candidates": candidates, "meanings": [list(g) for g in in_view]},
        tuple(f"clarify: try query '{m}' if '{query}' means {m} (in view)" for m in meanings),
    )


def miss_failure(query: str, detected: Detected, config: Config) -> SkillFailure:
    """NOT_FOUND or LOW_CONFIDENCE for a noun with no strong detection.

    LOW_CONFIDENCE (and its "relax the threshold" hint) only when a detection
    of a label the query *means* (not a weak, more general one, not a related
    one) is in view below the score threshold: relaxing never steers toward a
    different object.
    """
    matches, relevant, seen = detected.matches, detected.relevant, detected.seen
    what = parse_query(query).phrase  # "the spoon" → "spoon": "no spoon in view"
    label_evidence = _label_evidence(matches)
    meant = {m.label for m in matches if not m.is_weak}
    relevant = relevant[np.array([label in meant for label in relevant.labels], dtype=bool)]
    weak = _weak_evidence(seen, matches)
    if len(relevant):
        best = float(relevant.scores[0])
        relaxed = max(best - 0.05, 0.05)
        return SkillFailure(
            FailureCode.LOW_CONFIDENCE,
            f"'{query}' may be there ({relevant.labels[0]} {best:.2f}) but scores below "
            f"the threshold {config.detection.score_threshold:.2f}",
            evidence={
                "candidates": seen_evidence(relevant),
                "labels": label_evidence,
                "score_threshold": config.detection.score_threshold,
                **({"weak_candidates": weak} if weak else {}),
            },
            hints=(
                "move closer or improve the view of the object",
                f"recover: relax the threshold to see this {what}: "
                f"--set detection.score_threshold={relaxed:.2f}",
            ),
        )
    substitutes = _substitute_evidence(seen, matches, detected.lookup)
    message = f"no {what} in view; saw: {_seen_summary(seen)}"
    if weak:
        message += f"; {weak[0]['label']} is more general and needs confirmation"
    return SkillFailure(
        FailureCode.NOT_FOUND,
        message,
        evidence={
            "candidates": seen_evidence(seen),
            "labels": label_evidence,
            **({"weak_candidates": weak} if weak else {}),
            **({"substitutes": substitutes} if substitutes else {}),
        },
        hints=(
            *_try_hints(query, seen, matches, detected.lookup),
            "look elsewhere: turn the camera or move the robot",
        ),
    )
