"""What a miss says: the evidence of what was seen, the failure, and hints that never
steer a planner to another object than the one asked for.

Private to the skills. Every hint is a :class:`~vlaskills.hints.Hint`:

- recovery (pursues the object asked for): confirm a more general label in
  view, or a candidate below the threshold, with verify_object
  (``verify_candidate``); relax the threshold (``retry_with``) only toward a
  candidate of a label the query *means* that two detector members saw
  (:func:`independently_seen`); look closer or elsewhere (``move_camera``); an
  open-vocabulary detector for a word no label names (``enable_backend``);
- substitute: anything else in view, a different object, ordered by meaning;
- clarify: "the X" with several X, or a word with several meanings in view.

Nothing that is not in view is named.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..config import Config
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..perception.boxes import box_iou
from ..perception.query_parser import parse_query
from ..types import Detections, TextMatch

if TYPE_CHECKING:
    from ..perception_plugins.text_matcher import LabelLookup
    from ._pipeline import Detected

__all__ = [
    "SUPPORT_IOU",
    "ambiguous_failure",
    "independently_seen",
    "is_tie",
    "miss_failure",
    "no_label_failure",
    "seen_evidence",
    "sense_ambiguity",
]


# A sub-threshold candidate is seen again by another member when that member's box of a
# label the query means overlaps it this much (the IoU at which detections are matched).
SUPPORT_IOU = 0.5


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
            Hint.change_query(f"the {noun} on the left", "say which: by position", clarify=True),
            Hint.change_query(f"the nearest {noun}", "say which: by distance", clarify=True),
            Hint.change_query(f"any {noun}", f"say that any {noun} will do", clarify=True),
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
) -> list[Hint]:
    """Confirmations and substitutes for what is in view; never a label that is not.

    A weak (more general) label in view is a candidate to confirm: a recovery
    ``verify_candidate`` on its best box ("kitten" → the Cat: verify_object
    passes only if it can check "kitten"). A substitute is a different object
    than the query names, and says so: related labels (siblings, cousins)
    first, closest in meaning first, then the other labels in view by score.
    Labels the query means are not here.
    """
    in_view = set(seen.labels)
    weak = [label for label in _weak_labels(matches) if label in in_view]
    hints = []
    for label in weak:
        best = seen[np.array([x == label for x in seen.labels], dtype=bool)]
        hints.append(
            Hint.verify_candidate(
                query,
                best.xyxy[0],
                f"'{label.lower()}' is in view and is more general than '{query}': "
                f"confirm it is {query} before using it",
                label=label,
            )
        )
    hints += [
        Hint.change_query(
            label.lower(),
            f"'{label.lower()}' is in view, a different object than '{query}'; "
            "use it only if that will do",
            substitute=True,
        )
        for label in _substitutes(seen, matches, lookup)[:limit]
    ]
    return hints


def independently_seen(
    candidate: Detections, raw: Detections, wanted: set[str], floor: float, single: str
) -> set[str]:
    """The detector members that saw ``candidate`` (one detection) as a label the query
    means at or above ``floor``: from every raw box of such a label overlapping it by
    ``SUPPORT_IOU``, full frame or zoom.

    A closer look (the zoom) by the same model is not a second opinion: on a
    large candidate its crop is the whole frame and it repeats the same box and
    score (the astronaut photo's "bottle", the shuttle, at 0.17 in every pass).
    A detector without members (``data["member_scores"]`` absent) is one member,
    ``single``.
    """
    keep = np.array([label in wanted for label in raw.labels], dtype=bool)
    pool = raw[keep]
    if len(pool) == 0:
        return set()
    overlap = box_iou(pool.xyxy.reshape(-1, 4), candidate.xyxy[:1].reshape(-1, 4))[:, 0]
    by_member = pool.data.get("member_scores")
    members: set[str] = set()
    for i in np.flatnonzero(overlap >= SUPPORT_IOU):
        scores = (
            by_member[i] if by_member is not None and by_member[i] else {single: pool.scores[i]}
        )
        members |= {name for name, score in scores.items() if float(score) >= floor}
    return members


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
            Hint.enable_backend(
                "detector",
                "grounding_dino_onnx",
                f"select an open-vocabulary detector backend to look for '{query}'",
            ),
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
        tuple(
            Hint.change_query(m, f"if '{query}' means {m} ({m} is in view)", clarify=True)
            for m in meanings
        ),
    )


def miss_failure(
    query: str, detected: Detected, config: Config, description: str = ""
) -> SkillFailure:
    """NOT_FOUND or LOW_CONFIDENCE for a noun with no strong detection.

    LOW_CONFIDENCE only when a detection of a label the query *means* (not a
    weak, more general one, not a related one) is in view below the score
    threshold. Its hints: confirm the best candidate with verify_object
    (a re-detection on a closer crop that must reach the threshold); relax the
    threshold as a recovery only when every candidate the relaxed threshold
    admits was seen by two detector members (:func:`independently_seen`),
    else say why not (advice); look closer. ``description``: what verify_object
    is to confirm ("blue bottle" when ``query`` is its noun), default the query's.
    """
    matches, relevant, seen = detected.matches, detected.relevant, detected.seen
    what = parse_query(query).phrase  # "the spoon" → "spoon": "no spoon in view"
    label_evidence = _label_evidence(matches)
    meant = {m.label for m in matches if not m.is_weak}
    relevant = relevant[np.array([label in meant for label in relevant.labels], dtype=bool)]
    weak = _weak_evidence(seen, matches)
    if len(relevant):
        return _low_confidence(
            query, what, detected, relevant, meant, config, label_evidence, weak, description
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
            Hint.move_camera(
                "elsewhere", f"look elsewhere for the {what}: turn the camera or move"
            ),
        ),
    )


def _low_confidence(
    query: str,
    what: str,
    detected: Detected,
    relevant: Detections,
    meant: set[str],
    config: Config,
    label_evidence: list[dict[str, object]],
    weak: list[dict[str, object]],
    description: str = "",
) -> SkillFailure:
    settings = config.detection
    best = float(relevant.scores[0])
    relaxed = round(max(best - 0.05, settings.evidence_threshold), 2)
    admitted = relevant[relevant.scores >= relaxed]
    support = [
        independently_seen(
            admitted[np.array([i])],
            detected.raw,
            meant,
            settings.evidence_threshold,
            config.detector.backend,
        )
        for i in range(len(admitted))
    ]
    label = relevant.labels[0]
    if all(len(members) >= 2 for members in support):
        relax = Hint.retry_with(
            {"detection.score_threshold": relaxed},
            f"relax the score threshold to {relaxed:.2f}: {' and '.join(sorted(support[0]))} "
            f"both see this {what} ({label} {best:.2f})",
        )
    else:
        lone = next(i for i, members in enumerate(support) if len(members) < 2)
        seen_by = sorted(support[lone]) or ["no detector member above the evidence threshold"]
        relax = Hint.advice(
            f"relaxing the score threshold would accept a {admitted.labels[lone]} "
            f"{float(admitted.scores[lone]):.2f} seen only by {', '.join(seen_by)}: "
            "unconfirmed, it may be another object"
        )
    parsed = parse_query(query)
    description = description or " ".join([*parsed.colours, parsed.noun]) or what
    candidates = seen_evidence(relevant)
    for row, members in zip(candidates, support, strict=False):  # the admitted come first
        row["seen_by_members"] = sorted(members)
    return SkillFailure(
        FailureCode.LOW_CONFIDENCE,
        f"'{query}' may be there ({label} {best:.2f}) but scores below "
        f"the threshold {settings.score_threshold:.2f}",
        evidence={
            "candidates": candidates,
            "labels": label_evidence,
            "score_threshold": settings.score_threshold,
            **({"weak_candidates": weak} if weak else {}),
        },
        hints=(
            relax,
            Hint.verify_candidate(
                description,
                relevant.xyxy[0],
                f"confirm the {label} {best:.2f} is {description} with a closer look",
                label=label,
            ),
            Hint.move_camera("closer", f"move closer or improve the view of the {what}"),
        ),
    )
