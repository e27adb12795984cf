"""The pipeline every query skill shares: read the query once, detect, keep what the noun
means (zooming on a miss), segment and place the kept objects.

Private to the skills: find_object, ground_query (through :mod:`._grounding`),
verify_object and the skill table build on it and never on each other; the faces
call the skill table, never this module.

    read_query ─▶ Query (validated text + its parse, passed down, never re-read)
    detect_noun ─▶ Detected (raw / seen / relevant / strong detections of the noun)
    locate ─▶ FoundObject per detection, each with its pose or its ``pose_failure``
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from ..config import DetectionConfig
from ..failures import FailureCode, InputError, SkillFailure
from ..hints import Hint
from ..perception.boxes import nms, select
from ..perception.geometry import estimate_pose
from ..perception.masks import box_masks
from ..perception.query_parser import ANY_OBJECT, ParsedQuery, parse_query
from ..perception.zoom import candidate_crops, detect_tiles, plan_tiles
from ..runtime import Perception
from ..timing import RunContext
from ..types import Detections, Frame, Pose6D, TextMatch
from ._misses import no_label_failure
from .results import FoundObject

if TYPE_CHECKING:
    import threading
    from collections.abc import Callable

    from ..perception_plugins.text_matcher import LabelLookup

__all__ = [
    "BOX_LABEL",
    "MAX_QUERY_CHARS",
    "Detected",
    "ObjectContext",
    "Query",
    "TextProblem",
    "detect_noun",
    "given_object",
    "locate",
    "object_in_box",
    "place",
    "read_query",
    "text_problem",
    "validate_query",
]

MAX_QUERY_CHARS = 300
BOX_LABEL = "given box"  # a box says where, not what (verification re-detects)


@dataclass(frozen=True)
class Query:
    """A query that passed :func:`read_query`: its stripped text and how it parses."""

    text: str
    parsed: ParsedQuery

    @property
    def noun(self) -> str:
        return self.parsed.noun

    @property
    def is_plain(self) -> bool:
        """Nothing but a noun phrase: no attribute, relation or selector to resolve."""
        return self.parsed.is_plain and not self.parsed.unparsed


@dataclass(frozen=True)
class TextProblem:
    """Why a text can be no query, found before it is parsed: ``kind`` "empty" (not a
    string, or blank), "too_long" (``length`` > MAX_QUERY_CHARS characters) or
    "control" (``control``, the first control character, at index ``position``)."""

    kind: Literal["empty", "too_long", "control"]
    length: int = 0
    control: str = ""
    position: int = -1


def text_problem(text: object) -> TextProblem | None:
    """Why ``text`` can be no query (see :class:`TextProblem`), else None: the text
    checks of :func:`read_query`, for a face that words its refusals itself."""
    if not isinstance(text, str) or not text.strip():
        return TextProblem("empty")
    if len(text) > MAX_QUERY_CHARS:
        return TextProblem("too_long", len(text))
    # C0/C1 control characters and DEL; tab, newline and carriage return read as spaces
    control = next(
        (c for c in text if (c < " " and c not in "\t\n\r") or "\x7f" <= c < "\xa0"), None
    )
    if control is not None:
        return TextProblem("control", len(text), control, text.index(control))
    return None


def _refused_query(problem: TextProblem) -> SkillFailure:
    if problem.kind == "empty":
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query is empty; say what to look for",
            hints=(Hint.fix_input("pass a query such as 'coffee cup'", "query"),),
        )
    if problem.kind == "too_long":
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            f"the query has {problem.length} characters; at most {MAX_QUERY_CHARS} are accepted",
            hints=(Hint.fix_input("describe the object in a few words", "query"),),
        )
    control = problem.control
    name = "a NUL" if control == "\0" else f"the control character U+{ord(control):04X}"
    return SkillFailure(
        FailureCode.INVALID_INPUT,
        f"the query contains {name} at position {problem.position}; a query is plain words",
        hints=(
            Hint.fix_input(
                "pass the object's name without control characters, e.g. 'coffee cup'",
                "query",
            ),
        ),
    )


def read_query(query: object) -> Query | SkillFailure:
    """The validated, parsed query, or INVALID_INPUT for a query no skill can act on.

    Refused: a non-string or empty query, more than ``MAX_QUERY_CHARS``
    characters, a control character (a NUL is refused, never truncated at), and
    a query that names no object ("the", "the red one", punctuation): it must
    not be read as "any object". "any object" / "the largest object" name one.
    """
    problem = text_problem(query)
    if problem is not None:
        return _refused_query(problem)
    assert isinstance(query, str)  # text_problem refuses anything else
    text = query.strip()
    parsed = parse_query(text)
    if parsed.implicit_noun:
        return SkillFailure(
            FailureCode.INVALID_INPUT,
            "the query names no object; say what to look for",
            evidence={"query": query if len(query) <= 80 else query[:77] + "..."},
            hints=(
                Hint.fix_input(
                    "name the object, e.g. 'the red cup'; say 'any object' for whatever is there",
                    "query",
                ),
            ),
        )
    return Query(text, parsed)


def validate_query(query: object) -> SkillFailure | None:
    """INVALID_INPUT for a query no skill can act on (see :func:`read_query`), else None."""
    read = read_query(query)
    return read if isinstance(read, SkillFailure) else None


class ObjectContext(RunContext):
    """A run that continues from an object an earlier step found (a behaviour tree's
    blackboard ``target``): verify_object, localize_pose and propose_grasp act on it
    instead of finding their query again, so a tree's steps agree on one object."""

    def __init__(
        self,
        target: FoundObject,
        cancel: threading.Event | None = None,
        on_stage: Callable[[str], None] | None = None,
    ) -> None:
        super().__init__(cancel, on_stage)
        self.target = target


def given_object(context: RunContext) -> FoundObject | None:
    """The object an :class:`ObjectContext` carries; None for a plain run."""
    return context.target if isinstance(context, ObjectContext) else None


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
    context: RunContext,
    raw: Detections | None = None,
    position: str | None = None,
) -> Detected | SkillFailure:
    """Detect (or reuse ``raw``) and keep the detections whose label ``noun`` means.

    ``noun`` "object" (or "thing", "item": :data:`ANY_OBJECT`) means any label; a weak (more
    general) label is evidence, never a match. When the full-frame pass has no match, a
    tiled second look (config ``zoom``) runs first on the tiles nearest ``position``
    ("left", ...). Returns NOT_FOUND when no label of a closed-set detector means the noun.
    """
    config = perception.config.detection
    detector = perception.detector
    with context.stage("load"):
        detector.load()
    vocabulary = detector.vocabulary
    matches: tuple[TextMatch, ...] = ()
    lookup: LabelLookup | None = None
    zoomable = raw is None  # a reference noun reuses the target's pass, zoom included
    if vocabulary is None:  # open vocabulary: the detector reads the noun itself
        raw = perception.detect(frame, prompts=[noun], timings=context)  # once per frame
        wanted = set(raw.labels)
    else:
        if raw is None:
            raw = perception.detect(frame, timings=context)  # once per frame and config
        with context.stage("text_match"):
            matches, lookup = label_matches(perception, noun, vocabulary)
        wanted = {m.label for m in matches if not m.is_weak}
    with context.stage("select"):
        seen, relevant, strong = _select_wanted(raw, wanted, config)
        if vocabulary is not None and all(m.is_weak for m in matches):
            # only more general labels (or none): the detector has no label for the noun
            return no_label_failure(noun, vocabulary, seen, lookup, matches)
    zoom = perception.config.zoom
    # a detector that reads depth has nothing to read in an RGB tile (and needs none)
    tiles_help = not getattr(detector, "requires_depth", False)
    if zoomable and zoom.enabled and tiles_help and len(strong) == 0 and wanted:
        # small objects: a tiled second look, merged with the full-frame pass
        faint = raw[np.array([label in wanted for label in raw.labels], dtype=bool)]
        faint = faint[nms(faint.xyxy, faint.scores, config.nms_iou)]
        tiles = candidate_crops(faint.xyxy, frame.width, frame.height) + plan_tiles(
            frame.width, frame.height, zoom.grid, zoom.overlap, position
        )
        # the tiles look for the wanted labels only: a fused detector runs just the
        # members that can name them
        prompts = None if vocabulary is None else tuple(sorted(wanted))
        # once per frame too: a localize or grasp after the find reuses its second look
        key = (repr(perception.config.detector), repr(zoom), tuple(tiles), prompts)
        with context.stage("zoom"):  # its forward passes are counted here, not in "model"
            zoomed = perception.frame_cache.get_or_compute(
                frame,
                "zoom",
                key,
                lambda: detect_tiles(
                    detector, frame.rgb, tiles, zoom.budget_ms, context.fork(), prompts
                ),
            )
        # a tile sees part of the scene: only its answer to the query joins the evidence
        zoomed = zoomed.only(wanted)
        raw = Detections.merge([raw.with_data(zoom=(None,) * len(raw)), zoomed])
        with context.stage("select"):
            seen, relevant, strong = _select_wanted(raw, wanted, config)
    return Detected(noun, raw, seen, matches, relevant, strong, lookup)


def _select_wanted(
    raw: Detections, wanted: set[str], config: DetectionConfig
) -> tuple[Detections, Detections, Detections]:
    """(seen: any label above the evidence threshold; relevant: the wanted labels above
    it; strong: the relevant ones above the score threshold, one box per object).

    Each list keeps its own best ``max_detections``: a busy scene's other objects (the
    depth detector's many solids) never push the queried label out of ``relevant``."""
    seen = select(raw, config.evidence_threshold, config.nms_iou, config.max_detections)
    relevant = select(
        raw.only(wanted), config.evidence_threshold, config.nms_iou, config.max_detections
    )
    strong = relevant[relevant.scores >= config.score_threshold]
    # one object may score as several matching labels (Mug and Coffee cup): keep the best
    strong = strong[nms(strong.xyxy, strong.scores, config.nms_iou)]
    return seen, relevant, strong


def locate(
    perception: Perception,
    frame: Frame,
    detections: Detections,
    query: str,
    context: RunContext,
    with_pose: bool,
    segment: str = "all",
) -> list[FoundObject]:
    """Segment every detection (``segment`` "target": the first only, the others carry
    their box as mask, mask_source "box"); ``with_pose``, :func:`place` each one (its
    pose, or the failure that says why it has none, in ``pose_failure``)."""
    count = min(1, len(detections)) if segment == "target" else len(detections)
    with context.stage("segment"):
        masks, sources = _segment(perception, frame, detections.xyxy[:count])
    if count < len(detections):  # candidates are alternatives: a box says where they are
        rest = box_masks(detections.xyxy[count:], frame.height, frame.width)
        masks = np.concatenate([masks, rest])
        sources = sources + ["box"] * len(rest)
    found = [
        FoundObject(
            bbox=tuple(float(v) for v in detections.xyxy[i]),  # type: ignore[arg-type]
            score=float(detections.scores[i]),
            label=detections.labels[i],
            query=query,
            mask=masks[i],
            mask_source=sources[i],
        )
        for i in range(len(detections))
    ]
    return [place(perception, frame, f, context) for f in found] if with_pose else found


def place(
    perception: Perception, frame: Frame, found: FoundObject, context: RunContext
) -> FoundObject:
    """``found`` with its pose from depth, or with the pose failure (DEPTH_INVALID,
    NO_CAMERA_INFO, ...); unchanged without depth or when already placed."""
    if frame.depth is None or found.pose is not None or found.pose_failure is not None:
        return found
    with context.stage("pose"):
        outcome = estimate_pose(frame, found.mask, perception.config.pose)
    if isinstance(outcome, Pose6D):
        return replace(found, pose=outcome)
    return replace(found, pose_failure=outcome)


def object_in_box(
    perception: Perception,
    frame: Frame,
    box: tuple[float, ...],
    query: str,
    context: RunContext | None = None,
) -> FoundObject:
    """A FoundObject for a box the caller already knows (segmented, no detection).

    The box is clipped to the image; one wholly outside it is INVALID_INPUT. Its
    label is ``BOX_LABEL``: a box says where, not what (verification re-detects).
    """
    if len(box) != 4 or not all(np.isfinite(box)):
        raise InputError(f"box: expected [x1, y1, x2, y2], 4 finite numbers, got {_short(box)}")
    if not box[0] < box[2] or not box[1] < box[3]:
        raise InputError(f"box: expected x1 < x2 and y1 < y2, got {_short(box)}")
    clipped = np.clip(np.asarray(box, dtype=np.float64), 0, [frame.width, frame.height] * 2)
    if not clipped[0] < clipped[2] or not clipped[1] < clipped[3]:
        raise InputError(
            f"box {_short(box)} lies outside the {frame.width}x{frame.height} image",
            hints=[
                Hint.fix_input(
                    "pass the box in the image's pixels: 0 <= x1 < x2 <= width, likewise y",
                    "box",
                ),
            ],
        )
    xyxy = clipped.astype(np.float32)[None, :]
    detections = Detections(xyxy, np.ones(1), (BOX_LABEL,))
    (found,) = locate(perception, frame, detections, query, context or RunContext(), False)
    return found


def _short(values: tuple[float, ...]) -> str:
    """At most four values, for a message (a long box is never echoed in full)."""
    shown = ", ".join(f"{float(v):.6g}" for v in values[:4])
    return f"[{shown}, ... ({len(values)} values)]" if len(values) > 4 else f"[{shown}]"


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


def label_matches(
    perception: Perception, noun: str, vocabulary: tuple[str, ...]
) -> tuple[tuple[TextMatch, ...], LabelLookup | None]:
    """The labels of ``vocabulary`` that ``noun`` means, more general ones (weak) included,
    and the matcher's lookup when it gives one; "object", "thing"...: every label."""
    if noun in ANY_OBJECT:
        return tuple(TextMatch(noun, v, 1.0, "any") for v in vocabulary), None
    perception.text_matcher.load()
    lookup = _label_lookup(perception, noun, vocabulary)
    if lookup is not None:
        return lookup.matches + lookup.weak, lookup  # what match() returns
    return tuple(perception.text_matcher.match(noun, vocabulary)), None


def _label_lookup(
    perception: Perception, noun: str, vocabulary: tuple[str, ...]
) -> LabelLookup | None:
    """The matcher's weak / related / ambiguous answer, if it gives one (``lookup``)."""
    lookup = getattr(perception.text_matcher, "lookup", None)
    return lookup(noun, vocabulary) if callable(lookup) else None
