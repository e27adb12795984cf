"""Run an evaluation: every frame's detection, pose and queries, as flat records.

Per frame (an :class:`~.cases.EvalFrame`):

- detection (``measure_detection``): the configured detector's boxes at the score
  threshold (the detector gets the whole frame, depth too, through
  :func:`~vlaskills.backends.detect_frame`), after class-aware NMS, matched to the
  labels at IoU 0.5; the labels that count as an object's class are the text
  matcher's non-weak matches of its class name on the detector's vocabulary
  (:func:`class_labels`); matched again with any label accepted, for where the
  objects are whatever they are called (and, for a shape detector, its shape labels);
- pose: :func:`~vlaskills.perception.geometry.estimate_pose` on each posed object's
  labelled mask (the pose stage alone), compared with the true visible-surface
  centroid and the true centre, plus the shape-aware centre of :mod:`vlaskills.perception.centre`;
- queries: each through :func:`~vlaskills.skills.registry.run_skill` exactly as the
  CLI, MCP and ROS faces run it, with the frame's fed ground truth; the answer is
  classified (:data:`.metrics.OUTCOMES`), grasps are checked against the true shape.

Latency excludes the one-off model loading (the "load" stage).
"""

from __future__ import annotations

import inspect
import tempfile
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..backends import detect_frame
from ..config import override_config
from ..failures import SkillFailure, VlaskillsError
from ..perception.boxes import select
from ..perception.centre import fit_centre, surface_points
from ..perception.geometry import estimate_pose, quaternion_to_rotation
from ..runtime import Perception
from ..skills.localize_pose import Localization
from ..skills.registry import GraspPlan, Outcome, VerifiedObject, run_skill
from ..skills.results import FindResult
from ..timing import RunContext
from .cases import EvalFrame, ObjectTruth, QueryCase
from .feed import FrameRuntimes
from .metrics import (
    GraspCheck,
    axis_error_deg,
    check_grasp,
    classify,
    match_detections,
    principal_axis,
    rotation_error_deg,
    truth_for_box,
)

__all__ = [
    "DetectionRecord",
    "EvalRun",
    "ObjectDetection",
    "PoseRecord",
    "QueryRecord",
    "class_labels",
    "noise_of",
    "run_eval",
]

Tags = Mapping[str, str | float]


def noise_of(record: QueryRecord | PoseRecord) -> str:
    """The record's depth-noise preset ("untagged" for frames that do not name one)."""
    return str(record.tags.get("noise", "untagged"))


@dataclass(frozen=True)
class QueryRecord:
    frame: str
    query: str
    skill: str
    kind: str
    expected: str  # "target 3 | 4" or "NOT_FOUND"
    answer: str  # "target 3 (cup)", "target ? (no labelled object)" or a failure code
    outcome: str  # one of metrics.OUTCOMES
    latency_ms: float
    stages_ms: Mapping[str, float]
    tags: Tags
    grasp: GraspCheck | None = None


@dataclass(frozen=True)
class PoseRecord:
    """One object's pose from its labelled mask. Errors in mm and degrees (None: n/a)."""

    frame: str
    object_id: int
    label: str
    shape: str
    distance_m: float
    occlusion: float
    visible_px: int
    tags: Tags
    failure: str | None = None  # the estimate_pose failure code, if it failed
    surface_error_mm: float | None = None  # vs the true visible-surface centroid
    centre_error_mm: float | None = None  # the same estimate vs the true volumetric centre
    shape_centre_error_mm: float | None = None  # the shape-aware centre vs the true centre
    principal_axis_error_deg: float | None = None  # elongated objects: major axis vs truth
    fitted_axis_error_deg: float | None = None  # cylinders: the fitted axis vs truth
    rotation_error_deg: float | None = None  # symmetry-aware (metrics module docstring)
    latency_ms: float = 0.0


@dataclass(frozen=True)
class ObjectDetection:
    """One labelled object in a detection frame: was it found, and which labels are its class.

    labels: the detector labels that count as its class (empty: a class the detector
    does not know), from :func:`class_labels`.
    """

    object_id: int
    label: str
    detected: bool
    labels: tuple[str, ...]
    occlusion: float | None = None  # the labelled share of its silhouette hidden
    shape: str | None = None  # its true shape, when its pose is labelled
    localised: bool = False  # some detection of any label holds it (IoU >= 0.5, one each)
    found_label: str | None = None  # that detection's label

    @property
    def known(self) -> bool:
        return bool(self.labels)


@dataclass(frozen=True)
class DetectionRecord:
    frame: str
    true_positives: int
    false_positives: int
    missed: int
    missed_in_vocabulary: int  # misses of objects the detector has a label for
    detections: tuple[
        tuple[str, float, tuple[float, ...], int | None], ...
    ]  # label, score, box, id
    tags: Tags
    objects: tuple[ObjectDetection, ...] = ()  # every labelled object of the frame
    # class-agnostic: detections that hold some labelled object, however occluded (one
    # detection per object, greedy by score as the class-aware match)
    on_objects: int = 0


@dataclass
class EvalRun:
    dataset: str
    queries: list[QueryRecord] = field(default_factory=list)
    poses: list[PoseRecord] = field(default_factory=list)
    detections: list[DetectionRecord] = field(default_factory=list)
    frames: int = 0
    elapsed_s: float = 0.0
    score_threshold: float = 0.0


def _mm(a: Iterable[float], b: Iterable[float]) -> float:
    return float(np.linalg.norm(np.subtract(tuple(a), tuple(b)))) * 1000.0


def _pose_record(case: EvalFrame, obj: ObjectTruth, perception: Perception) -> PoseRecord | None:
    truth, frame = obj.pose, case.frame
    if truth is None or obj.mask is None or frame.depth is None or frame.intrinsics is None:
        return None
    base = {
        "frame": case.name,
        "object_id": obj.id,
        "label": obj.label,
        "shape": truth.shape,
        "distance_m": float(np.linalg.norm(truth.position)),
        "occlusion": float(obj.occlusion or 0.0),
        "visible_px": int(np.count_nonzero(obj.mask)),
        "tags": case.tags,
    }
    config = perception.config.pose
    start = time.perf_counter()
    pose = estimate_pose(frame, obj.mask, config)
    latency = (time.perf_counter() - start) * 1000.0
    if isinstance(pose, SkillFailure):
        return PoseRecord(**base, failure=pose.code.value, latency_ms=latency)  # type: ignore[arg-type]
    rotation = quaternion_to_rotation(pose.orientation)
    axis = principal_axis(truth)
    fit = None
    if truth.shape in ("cylinder", "sphere"):
        fit = fit_centre(surface_points(frame, obj.mask, config), truth.shape)
    fitted_axis = None
    if fit is not None and fit.axis is not None:
        fitted_axis = axis_error_deg(fit.axis, quaternion_to_rotation(truth.orientation)[:, 2])
    visible = truth.visible_centroid
    return PoseRecord(
        **base,  # type: ignore[arg-type]
        surface_error_mm=None if visible is None else _mm(pose.position, visible),
        centre_error_mm=_mm(pose.position, truth.position),
        shape_centre_error_mm=None if fit is None else _mm(fit.centre, truth.position),
        principal_axis_error_deg=None if axis is None else axis_error_deg(rotation[:, 0], axis),
        fitted_axis_error_deg=fitted_axis,
        rotation_error_deg=rotation_error_deg(rotation, truth),
        latency_ms=latency,
    )


def class_labels(
    names: Iterable[str], vocabulary: Sequence[str] | None, perception: Perception
) -> dict[str, frozenset[str]]:
    """Class name → the detector labels that count as it: the text matcher's non-weak matches.

    A weak (more general) label, "vehicle" for a motorcycle, is not the class; a
    class with no label is one the detector does not know. An open-vocabulary
    detector (``vocabulary`` None) is prompted with the names, so each is its own label.
    """
    names = sorted(set(names))
    if vocabulary is None:
        return {name: frozenset({name}) for name in names}
    matcher = perception.text_matcher
    matcher.load()
    return {
        name: frozenset(m.label for m in matcher.match(name, vocabulary) if not m.is_weak)
        for name in names
    }


def _detections(case: EvalFrame, perception: Perception) -> DetectionRecord:
    detector = perception.detector
    detector.load()
    names = [c.name for c in case.categories] or sorted({o.label for o in case.objects})
    vocabulary = detector.vocabulary
    prompts = None if vocabulary is not None else names
    if "frame" in inspect.signature(detector.detect).parameters:  # depth too, for a reader
        raw = detect_frame(detector, case.frame, prompts=prompts)
    else:  # the original protocol (test doubles may omit timings)
        raw = detector.detect(case.frame.rgb, prompts=prompts)
    settings = perception.config.detection
    found = select(raw, settings.score_threshold, settings.nms_iou, settings.max_detections)
    accepts = class_labels((o.label for o in case.objects), vocabulary, perception)
    classes = {name: set(labels) for name, labels in accepts.items()}
    match = match_detections(found.xyxy, found.scores, found.labels, case.objects, classes)
    matched = dict(match.true_positives)
    hit = set(matched.values())
    # the same matching with every label accepted: where the objects are, whatever named
    anything = {o.label: set(found.labels) for o in case.objects}
    located = match_detections(found.xyxy, found.scores, found.labels, case.objects, anything)
    label_of = {obj: found.labels[i] for i, obj in located.true_positives}
    missed_known = sum(1 for i in match.missed if accepts.get(case.object(i).label))
    return DetectionRecord(
        frame=case.name,
        true_positives=len(match.true_positives),
        false_positives=len(match.false_positives),
        missed=len(match.missed),
        missed_in_vocabulary=missed_known,
        detections=tuple(
            (
                found.labels[i],
                round(float(found.scores[i]), 3),
                tuple(round(float(v), 1) for v in found.xyxy[i]),
                matched.get(i),
            )
            for i in range(len(found))
        ),
        tags=case.tags,
        objects=tuple(
            ObjectDetection(
                o.id,
                o.label,
                o.id in hit,
                tuple(sorted(accepts[o.label])),
                occlusion=o.occlusion,
                shape=None if o.pose is None else o.pose.shape,
                localised=o.id in label_of,
                found_label=label_of.get(o.id),
            )
            for o in case.objects
        ),
        on_objects=len(located.true_positives),
    )


def _target_box(outcome: Outcome) -> tuple[float, float, float, float] | None:
    if isinstance(outcome, FindResult | VerifiedObject | Localization):
        return outcome.target.bbox
    if isinstance(outcome, GraspPlan):
        return outcome.localization.target.bbox
    return None


def _query_record(case: EvalFrame, query: QueryCase, perception: Perception) -> QueryRecord:
    timings = RunContext()
    start = time.perf_counter()
    try:
        outcome: Outcome = run_skill(
            query.skill, perception, case.frame, {"query": query.query}, timings
        )
    except VlaskillsError as exc:  # a broken case must not end the evaluation
        outcome = exc.to_failure()
    elapsed = (time.perf_counter() - start) * 1000.0 - timings.timings.ms.get("load", 0.0)
    grasp = None
    if isinstance(outcome, SkillFailure):
        code: str | None = outcome.code.value
        target = None
        answer = outcome.code.value
    else:
        code = None
        box = _target_box(outcome)
        target = None if box is None else truth_for_box(box, case.objects)
        answer = (
            "target ? (no labelled object)"
            if target is None
            else f"target {target.id} ({target.label})"
        )
        if isinstance(outcome, GraspPlan) and target is not None and target.pose is not None:
            g = outcome.grasp
            closing = quaternion_to_rotation(g.pose.orientation)[:, 1]
            max_opening = perception.config.grasp.max_opening
            grasp = check_grasp(g.pose.position, closing, g.width, target.pose, max_opening)
    expected = " | ".join(query.failures) or "target " + " | ".join(str(t) for t in query.targets)
    return QueryRecord(
        frame=case.name,
        query=query.query,
        skill=query.skill,
        kind=query.kind,
        expected=expected,
        answer=answer,
        outcome=classify(query, code, target),
        latency_ms=max(elapsed, 0.0),
        stages_ms={k: v for k, v in timings.rounded().items() if k != "load"},
        tags=case.tags,
        grasp=grasp,
    )


def run_eval(
    frames: Iterable[EvalFrame],
    perception: Perception,
    *,
    dataset: str = "",
    progress: Callable[[str], None] | None = None,
) -> EvalRun:
    """Evaluate ``frames`` with ``perception`` (its registry must know ``ground_truth``)."""
    run = EvalRun(dataset, score_threshold=perception.config.detection.score_threshold)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="vlaskills-eval-") as tmp:
        runtimes = FrameRuntimes(perception, Path(tmp))
        for case in frames:
            run.frames += 1
            if progress is not None:
                progress(f"{case.name}: {len(case.objects)} objects, {len(case.queries)} queries")
            if case.measure_detection:
                plain = perception
                if case.overrides:
                    plain = perception.derive(override_config(perception.config, case.overrides))
                run.detections.append(_detections(case, plain))
            for obj in case.objects:
                record = _pose_record(case, obj, perception)
                if record is not None:
                    run.poses.append(record)
            runtime = runtimes.for_frame(case)
            for query in case.queries:
                run.queries.append(_query_record(case, query, runtime))
    run.elapsed_s = time.perf_counter() - start
    return run
