"""FindObject: find an object by description; segment it; estimate its pose when depth is given.

    detect → keep what the query's words mean (text matcher) → threshold + NMS
    → choose the best → segment → pose (with depth)

Queries with attributes or relations ("the red cup left of the bottle") are
handed to GroundQuery, which filters and selects among the same candidates.
Misses are results: NOT_FOUND when no detection means the query (with what
*was* seen and the words the detector knows), LOW_CONFIDENCE when the object
is there but below the threshold.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from ..config import Config, DetectionConfig
from ..failures import FailureCode, SkillFailure
from ..perception.boxes import nms, select
from ..perception.geometry import estimate_pose
from ..perception.masks import box_masks
from ..perception.query_parser import parse_query
from ..perception.zoom import candidate_crops, detect_tiles, plan_tiles
from ..runtime import Perception
from ..timing import Timings
from ..types import Detections, Frame, Pose6D, TextMatch

if TYPE_CHECKING:
    from ..perception_plugins.text_matcher import LabelLookup
from .results import FindResult, FoundObject

__all__ = ["Detected", "FindResult", "FoundObject", "detect_noun", "find_object", "validate_query"]

MAX_QUERY_CHARS = 300


def validate_query(query: str) -> SkillFailure | None:
    """INVALID_INPUT for a query no skill can act on, else None.

    Refused: a non-string or empty query, more than ``MAX_QUERY_CHARS``
    characters, a control character (a NUL is refused, never truncated at), and
    a query that names no object ("the", "the red one", punctuation): it must
    not be read as "any object". "any object" / "the largest object" name one.
    """
    if not isinstance(query, str) or not query.strip():
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query is empty; say what to look for",
            hints=("pass a query such as 'coffee cup'",),
        )
    if len(query) > MAX_QUERY_CHARS:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"the query has {len(query)} characters; at most {MAX_QUERY_CHARS} are accepted",
            hints=("describe the object in a few words",),
        )
    # C0/C1 control characters and DEL; tab, newline and carriage return read as spaces
    control = next(
        (c for c in query if (c < " " and c not in "\t\n\r") or "\x7f" <= c < "\xa0"), None
    )
    if control is not None:
        name = "a NUL" if control == "\0" else f"the control character U+{ord(control):04X}"
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"the query contains {name} at position {query.index(control)}; a query is plain words",
            hints=("pass the object's name without control characters, e.g. 'coffee cup'",),
        )
    if parse_query(query).implicit_noun:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query names no object; say what to look for",
            evidence={"query": query if len(query) <= 80 else query[:77] + "..."},
            hints=("name the object, e.g. 'the red cup'; say 'any object' for whatever is there",),
        )
    return None


@dataclass(frozen=True, eq=False)
class Detected:
    """What one detector pass holds for a noun phrase."""

    noun: str
    raw: Detections  # every candidate the detector returned (reused for reference nouns)
    seen: Detections  # any label, above the evidence threshold, after NMS
    matches: tuple[TextMatch, ...]  # the labels the noun may mean
    relevant: Detections  # matching labels above the evidence threshold
    strong: Detections  # matching labels above the score threshold, one box per object
    # the text matcher's full answer (weak, related, ambiguous), when it gives one
    lookup: LabelLookup | None = None


def detect_noun(
    perception: Perception,
    frame: Frame,
    noun: str,
    timings: Timings,
    raw: Detections | None = None,
    position: str | None = None,
) -> Detected | SkillFailure:
    """Detect (or reuse ``raw``) and keep the detections whose label ``noun`` means.

    ``noun`` "object" means any label; a weak (more general) label is evidence,
    never a match. When the full-frame pass has no match, a tiled second look
    (config ``zoom``) runs first on the tiles nearest ``position`` ("left", ...).
    Returns NOT_FOUND when no label of a closed-set detector means the noun.
    """
    config = perception.config.detection
    detector = perception.detector
    with timings.stage("load"):
        detector.load()
    vocabulary = detector.vocabulary
    matches: tuple[TextMatch, ...] = ()
    lookup: LabelLookup | None = None
    zoomable = raw is None  # a reference noun reuses the target's pass, zoom included
    if vocabulary is None:  # open vocabulary: the detector reads the noun itself
        raw = detector.detect(frame.rgb, prompts=[noun], timings=timings)
        wanted = set(raw.labels)
    else:
        if raw is None:
            raw = detector.detect(frame.rgb, timings=timings)
        with timings.stage("text_match"):
            if noun == "object":
                matches = tuple(TextMatch(noun, v, 1.0, "any") for v in vocabulary)
            else:
                perception.text_matcher.load()
                lookup = _label_lookup(perception, noun, vocabulary)
                if lookup is not None:
                    matches = lookup.matches + lookup.weak  # what match() returns
                else:
                    matches = perception.text_matcher.match(noun, vocabulary)
        wanted = {m.label for m in matches if not m.is_weak}
    with timings.stage("select"):
        seen, relevant, strong = _select_wanted(raw, wanted, config)
        if vocabulary is not None and all(m.is_weak for m in matches):
            # only more general labels (or none): the detector has no label for the noun
            return _no_label_failure(noun, vocabulary, seen, lookup, matches)
    zoom = perception.config.zoom
    if zoomable and zoom.enabled and len(strong) == 0 and wanted:
        # small objects: a tiled second look, merged with the full-frame pass
        faint = raw[np.array([label in wanted for label in raw.labels], dtype=bool)]
        faint = faint[nms(faint.xyxy, faint.scores, config.nms_iou)]
        tiles = candidate_crops(faint.xyxy, frame.width, frame.height) + plan_tiles(
            frame.width, frame.height, zoom.grid, zoom.overlap, position
        )
        with timings.stage("zoom"):  # its forward passes are counted here, not in "model"
            zoomed = detect_tiles(
                detector, frame.rgb, tiles, zoom.budget_ms, Timings(timings.cancel)
            )
        # a tile sees part of the scene: only its answer to the query joins the evidence
        zoomed = zoomed.only(wanted)
        raw = Detections.merge([raw.with_data(zoom=(None,) * len(raw)), zoomed])
        with timings.stage("select"):
            seen, relevant, strong = _select_wanted(raw, wanted, config)
    return Detected(noun, raw, seen, matches, relevant, strong, lookup)


def _select_wanted(
    raw: Detections, wanted: set[str], config: DetectionConfig
) -> tuple[Detections, Detections, Detections]:
    """(seen: any label above the evidence threshold; relevant: the wanted labels among
    them; strong: the relevant ones above the score threshold, one box per object)."""
    seen = select(raw, config.evidence_threshold, config.nms_iou, config.max_detections)
    relevant = seen[np.array([label in wanted for label in seen.labels], dtype=bool)]
    strong = relevant[relevant.scores >= config.score_threshold]
    # one object may score as several matching labels (Mug and Coffee cup): keep the best
    strong = strong[nms(strong.xyxy, strong.scores, config.nms_iou)]
    return seen, relevant, strong


def locate(
    perception: Perception,
    frame: Frame,
    detections: Detections,
    query: str,
    timings: Timings,
    with_pose: bool,
) -> tuple[list[FoundObject], dict[int, SkillFailure]]:
    """Segment every detection; with depth, give each a pose (failures by index)."""
    with timings.stage("segment"):
        masks, sources = _segment(perception, frame, detections.xyxy)
    found = []
    failures: dict[int, SkillFailure] = {}
    for i in range(len(detections)):
        pose = None
        if with_pose and frame.depth is not None:
            with timings.stage("pose"):
                outcome = estimate_pose(frame, masks[i], perception.config.pose)
            if isinstance(outcome, Pose6D):
                pose = outcome
            else:
                failures[i] = outcome
        found.append(
            FoundObject(
                bbox=tuple(float(v) for v in detections.xyxy[i]),  # type: ignore[arg-type]
                score=float(detections.scores[i]),
                label=detections.labels[i],
                query=query,
                mask=masks[i],
                mask_source=sources[i],
                pose=pose,
            )
        )
    return found, failures


def find_object(
    perception: Perception,
    frame: Frame,
    query: str,
    *,
    with_pose: bool = True,
    timings: Timings | None = None,
) -> FindResult | SkillFailure:
    """Find ``query`` in ``frame``. With depth and intrinsics, the target gets a Pose6D."""
    if failure := validate_query(query):
        return failure
    query = query.strip()
    timings = timings or Timings()
    parsed = parse_query(query)
    if (not parsed.is_plain or parsed.unparsed) and not _is_label(query, perception):
        from .ground_query import ground_query

        return ground_query(perception, frame, query, with_pose=with_pose, timings=timings)
    detected = detect_noun(perception, frame, parsed.noun, timings, position=parsed.position)
    if isinstance(detected, SkillFailure):
        return detected
    if len(detected.strong) == 0:
        return miss_failure(query, detected, perception.config)
    strong = detected.strong
    if failure := sense_ambiguity(query, detected):
        return failure
    if parsed.quantifier == "the" and is_tie(strong.scores, perception.config):
        return ambiguous_failure(query, parsed.noun, seen_evidence(strong))
    # only the target gets a pose: candidates are alternatives, not destinations
    candidates, _ = locate(perception, frame, detected.strong, query, timings, with_pose=False)
    target = candidates[0]
    pose_failure = None
    if with_pose and frame.depth is not None:
        with timings.stage("pose"):
            pose = estimate_pose(frame, target.mask, perception.config.pose)
        if isinstance(pose, SkillFailure):
            pose_failure = pose
        else:
            target = with_pose_of(target, pose)
            candidates[0] = target
    return FindResult(
        query,
        target,
        tuple(candidates),
        detected.matches,
        detected.seen,
        frame.frame_id,
        frame.stamp,
        pose_failure,
    )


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


def _is_label(query: str, perception: Perception) -> bool:
    """A label that reads like an attribute ("red blob", "High heels") is still just a label."""
    vocabulary = perception.detector.vocabulary or ()
    words = [w for w in query.lower().split() if w not in ("the", "a", "an", "any")]
    return " ".join(words) in {label.lower() for label in vocabulary}


def _segment(
    perception: Perception, frame: Frame, xyxy: np.ndarray
) -> tuple[np.ndarray, list[str]]:
    """Masks from the configured segmenter; a mask too small for its box falls back."""
    segmenter = perception.segmenter
    segmenter.load()
    masks = segmenter.segment(frame, xyxy)
    name = perception.config.segmenter.backend
    sources = [name] * len(xyxy)
    settings = perception.config.segmentation
    box_areas = np.clip(xyxy[:, 2] - xyxy[:, 0], 0, None) * np.clip(
        xyxy[:, 3] - xyxy[:, 1], 0, None
    )
    areas = np.count_nonzero(masks.reshape(len(xyxy), -1), axis=1)
    weak = areas < settings.min_mask_fraction * box_areas
    if weak.any():
        if settings.fallback == "box":
            fallback = box_masks(xyxy[weak], frame.height, frame.width)
        else:
            backup = perception.backend_named("segmenter", settings.fallback)
            backup.load()
            fallback = backup.segment(frame, xyxy[weak])
        masks = masks.copy()
        masks[weak] = fallback
        for i in np.flatnonzero(weak):
            sources[i] = settings.fallback
    return masks, sources


def with_pose_of(found: FoundObject, pose: Pose6D) -> FoundObject:
    return replace(found, pose=pose)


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


def _label_lookup(
    perception: Perception, noun: str, vocabulary: tuple[str, ...]
) -> LabelLookup | None:
    """The matcher's weak / related / ambiguous answer, if it gives one (``lookup``)."""
    lookup = getattr(perception.text_matcher, "lookup", None)
    return lookup(noun, vocabulary) if callable(lookup) else None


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


def _no_label_failure(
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
