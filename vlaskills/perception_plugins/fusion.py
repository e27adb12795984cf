"""``fusion`` detector: several closed-set detectors as one, with one vocabulary.

    each member detects → its scores are calibrated → its labels harmonised
    → per-member NMS → boxes of the same label from different members that
    overlap are fused (score-weighted box average, best calibrated score)

Why each step:

- **Calibration**: members' raw scores mean different things (NanoDet's 0.3 is
  a guess where the SSD's 0.3 is a fair bet), so each member's score goes
  through ``sigmoid(scale · logit(s) + offset)`` with its own (scale, offset);
  the defaults were fitted so that one ``detection.score_threshold`` keeps the
  same precision for every member (docs/detectors.md has the measurements).
- **Harmonised labels**: the same object class under two names becomes one
  label ("Coffee cup"/"Mug" with COCO "cup", "Table" with "dining table").
  Only labels that name the same class are merged; a more general label
  (Open Images "Vehicle") stays its own, so the text matcher can treat it as
  the weak evidence it is.
- **No word, no vote**: a member cannot name a class it has no label for, so
  it names the nearest one it has (the Open Images SSD calls a motorcycle's
  rear half "Bicycle"). A detection seen by one member only, lying mostly
  (``CONFUSION_OVERLAP`` of its area) inside a better-scored detection of a
  label that member lacks, is that confusion and is dropped.
- **One box, one name**: two labels on (nearly) the same box cannot both be
  right. A detection whose box overlaps a better-scored one of another label by
  ``agnostic_iou`` is dropped (NanoDet's "person" 0.52 on the box where the
  SSD's "cat" scores 0.94), so a query for it does not return the other object.
- **Provenance**: every fused detection keeps ``data["source"]`` (the members
  that saw it, comma-separated) and ``data["member_scores"]``, so a miss can
  say what each member saw.
- **Shapes join names**: a member whose detections carry ``data["shape"]`` (the
  ``depth_objects`` detector: solids from depth, labelled by shape) names no
  class. Its segment of an object that a named member also saw (box IoU of at
  least ``shape_iou`` with a named detection scoring ``name_score`` or more)
  becomes one candidate: the named member's label, box and score, the segment's
  shape fit and its mask in ``data["depth_mask"]`` (measured pixels of one solid:
  tighter than a box, so a segmenter may take it). A segment no confident name
  covers stays a candidate of its shape ("box", "cylinder", "sphere", "object"):
  the text matcher lets it answer a shape word or "object", and treats it as the
  more general, weak evidence for a specific noun ("the can" needs confirmation).
  Its score is its fit share times ``shape_score``: a share says how well a solid
  fits, not how sure a name is, so unnamed solids rank below confident names.
  Members that need a frame get it (:func:`vlaskills.backends.detect_frame`); a
  frame without depth skips the depth member (NO_DEPTH) and fuses the rest.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..backends import Detector, detect_frame
from ..failures import FailureCode, InputError
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.boxes import box_iou, nms
from ..schema import doc
from ..timing import RunContext
from ..types import Detections, Frame

__all__ = ["CONFUSION_OVERLAP", "HARMONISED_LABELS", "FusedDetector", "FusionParams", "fuse"]

CONFUSION_OVERLAP = 0.5  # of a lone member's box inside a detection it has no word for
# Platt fits on the labelled real frames (scripts/tune_detectors.py, docs/detectors.md);
# config/default.yaml carries the same values
FITTED_CALIBRATION: Mapping[str, tuple[float, float]] = {
    "nanodet": (1.35, -0.70),
    "mobilenet_ssd": (1.63, -0.24),
}

# A member's label → the fused label, for labels that name the same class. Labels not
# listed are lower-cased and kept as they are (they name a class of their own).
HARMONISED_LABELS: Mapping[str, str] = {
    "Mug": "cup",  # COCO's "cup" boxes cover mugs and coffee cups
    "Coffee cup": "cup",
    "Table": "dining table",  # COCO's tables are all "dining table"
    "Cattle": "cow",
    "Computer mouse": "mouse",  # COCO's "mouse" is the computer mouse
}


@dataclass(frozen=True)
class FusionParams:
    members: tuple[str, ...] = doc(
        ("nanodet", "mobilenet_ssd"),
        help="detector backend names; each reads its own section (detector.<name>)",
    )
    calibration: Mapping[str, Any] = doc(
        help="member → [scale, offset] on the logit of its score (Platt scaling; absent: "
        "[1, 0]), fitted on the labelled real frames by scripts/tune_detectors.py: one "
        "threshold, one meaning",
        default_factory=lambda: dict(FITTED_CALIBRATION),
    )
    member_nms_iou: float = doc(0.5, help="one box per object within a member, before fusing")
    fusion_iou: float = doc(
        0.55, help="same label, different members, this much overlap: one object"
    )
    agnostic_iou: float = doc(0.8, help="two labels on one box: the weaker is dropped")
    shape_iou: float = doc(
        0.5, help="a shape member's segment and a named detection this much overlapping: one"
    )
    name_score: float = doc(
        0.3, help="a named detection this confident gives its label to the segment it covers"
    )
    shape_score: float = doc(
        0.5,
        help="a segment no name covers scores its fit share times this: a fit share is no "
        "detection confidence, and a solid nothing names ranks below confident names",
    )

    def __post_init__(self) -> None:
        if not self.members:
            raise ValueError("members: expected at least one detector backend name")
        if "fusion" in self.members:
            raise ValueError("members: a fusion cannot contain itself")
        for name, pair in self.calibration.items():
            ok = (
                isinstance(pair, (list, tuple))
                and len(pair) == 2
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in pair)
                and pair[0] > 0
            )
            if not ok:
                raise ValueError(
                    f"calibration.{name}: expected [scale > 0, offset] (finite), got {pair!r}"
                )
        calibration = {name: (float(a), float(b)) for name, (a, b) in self.calibration.items()}
        object.__setattr__(self, "calibration", calibration)
        if not 0.0 < self.shape_score <= 1.0:
            raise ValueError(f"shape_score: expected a factor in (0, 1], got {self.shape_score}")
        if not 0.0 <= self.name_score <= 1.0:
            raise ValueError(f"name_score: expected a score in [0, 1], got {self.name_score}")
        for key in ("member_nms_iou", "fusion_iou", "agnostic_iou", "shape_iou"):
            value = getattr(self, key)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{key}: expected an IoU in (0, 1], got {value}")

    def scale_offset(self, member: str) -> tuple[float, float]:
        scale, offset = self.calibration.get(member, (1.0, 0.0))
        return float(scale), float(offset)


def harmonise(label: str) -> str:
    return HARMONISED_LABELS.get(label, label.lower())


def calibrate(scores: np.ndarray, scale: float, offset: float) -> np.ndarray:
    """sigmoid(scale · logit(s) + offset), elementwise; identity for (1, 0)."""
    if scale == 1.0 and offset == 0.0:
        return scores.astype(np.float32)
    s = np.clip(scores.astype(np.float64), 1e-6, 1 - 1e-6)
    z = scale * np.log(s / (1 - s)) + offset
    return (1.0 / (1.0 + np.exp(-z))).astype(np.float32)


class FusedDetector:
    """Implements :class:`vlaskills.backends.Detector` over several member detectors."""

    def __init__(
        self, params: FusionParams, models: ModelStore, sibling: Callable[[str], Any]
    ) -> None:
        self.params = params
        self.members: list[tuple[str, Detector]] = [(n, sibling(n)) for n in params.members]
        vocabularies: list[str] = []
        for name, member in self.members:
            if member.vocabulary is None:
                raise ValueError(
                    f"members: '{name}' is open-vocabulary; fusion merges closed-set detectors"
                )
            vocabularies.extend(harmonise(label) for label in member.vocabulary)
        self.vocabulary: tuple[str, ...] | None = tuple(dict.fromkeys(vocabularies))
        self._vocabularies = {
            name: frozenset(harmonise(label) for label in member.vocabulary or ())
            for name, member in self.members
        }

    def load(self) -> None:
        for _, member in self.members:
            member.load()

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
        frame: Frame | None = None,
    ) -> Detections:
        """Every member's detections fused; ``frame`` (with depth) reaches the members
        that take one, and a depth member without depth is skipped. With ``prompts``
        (labels), a member with no word for any of them does not run: the zoom's tiles
        for "a box" run the one member that knows boxes."""
        timings = timings or RunContext()
        wanted = None if prompts is None else frozenset(prompts)
        parts = []
        for name, member in self.members:
            if wanted is not None and not wanted & self._vocabularies[name]:
                continue
            own = timings.fork()
            try:
                if frame is not None:
                    raw = detect_frame(member, frame, timings=own)
                else:
                    raw = member.detect(rgb, timings=own)
            except InputError as exc:
                if exc.code is not FailureCode.NO_DEPTH:
                    raise
                continue  # a depth member on a colour-only frame adds nothing
            for stage, ms in own.timings.ms.items():  # "model" sums every member's pass
                timings.timings.record(stage, ms)
                timings.timings.record(f"{stage}.{name}", ms)
            parts.append((name, raw))
        with timings.stage("fuse"):
            fused = fuse(parts, self.params, self._vocabularies)
        return fused.only(prompts)


def fuse(
    parts: Sequence[tuple[str, Detections]],
    params: FusionParams,
    vocabularies: Mapping[str, frozenset[str]] | None = None,
) -> Detections:
    """Calibrate, harmonise, NMS within each member, then fuse across members.

    With ``vocabularies`` (member → its harmonised labels), a lone member's
    detection inside a better one of a class it has no word for is dropped.
    """
    shaped = [(name, raw) for name, raw in parts if "shape" in raw.data and len(raw)]
    named = [(name, raw) for name, raw in parts if "shape" not in raw.data]
    kept = []
    for name, raw in named:
        if len(raw) == 0:
            continue
        scale, offset = params.scale_offset(name)
        labels = tuple(harmonise(label) for label in raw.labels)
        scores = calibrate(raw.scores, scale, offset)
        _, class_ids = np.unique(np.asarray(labels), return_inverse=True)
        order = nms(raw.xyxy, scores, params.member_nms_iou, class_ids)
        kept.append(
            Detections(
                raw.xyxy[order],
                scores[order],
                tuple(labels[i] for i in order),
                data={
                    "source": (name,) * len(order),
                    "member_scores": tuple({name: round(float(scores[i]), 3)} for i in order),
                },
            )
        )
    merged = Detections.merge(kept)
    fused = merged
    if len(merged):
        fused = _fuse_boxes(merged, params.fusion_iou)
        fused = fused[nms(fused.xyxy, fused.scores, params.agnostic_iou)]  # one name per box
        if vocabularies is not None:
            fused = _drop_confusions(fused, vocabularies)
    for name, raw in shaped:
        fused = _attach_shapes(fused, name, raw, params)
    return fused


_SHAPE_KEYS = ("shape", "centre_m", "size_m", "depth_mask")


def _attach_shapes(
    named: Detections, member: str, shapes: Detections, params: FusionParams
) -> Detections:
    """Each shape segment joins the confident named detection it overlaps most (by box
    IoU >= ``shape_iou``; one segment per detection, best overlap first), else stays a
    candidate of its own, labelled by its shape."""
    masks = shapes.masks
    n = len(named)
    joined: dict[int, int] = {}  # named index → segment index
    if n:
        iou = box_iou(shapes.xyxy, named.xyxy)  # (segments, named)
        iou[:, named.scores < params.name_score] = 0.0
        for flat in np.argsort(-iou, axis=None, kind="stable"):
            s, d = divmod(int(flat), n)
            if iou[s, d] < params.shape_iou:
                break
            if d not in joined and s not in joined.values():
                joined[d] = s
    taken = set(joined.values())
    alone = [s for s in range(len(shapes)) if s not in taken]

    def extras(s: int | None) -> dict[str, Any]:
        if s is None:
            return dict.fromkeys(_SHAPE_KEYS)
        return {
            "shape": shapes.data["shape"][s],
            "centre_m": shapes.data.get("centre_m", (None,) * len(shapes))[s],
            "size_m": shapes.data.get("size_m", (None,) * len(shapes))[s],
            "depth_mask": None if masks is None else masks[s],
        }

    rows = [extras(joined.get(d)) for d in range(n)] + [extras(s) for s in alone]
    source = [
        f"{named.data['source'][d]},{member}" if d in joined else named.data["source"][d]
        for d in range(n)
    ] + [member] * len(alone)
    member_scores = [
        {**named.data["member_scores"][d], member: round(float(shapes.scores[joined[d]]), 3)}
        if d in joined
        else named.data["member_scores"][d]
        for d in range(n)
    ] + [{member: round(float(shapes.scores[s]), 3)} for s in alone]
    return Detections(
        np.concatenate([named.xyxy, shapes.xyxy[alone]]).astype(np.float32).reshape(-1, 4),
        np.concatenate([named.scores, shapes.scores[alone] * params.shape_score]).astype(
            np.float32
        ),
        named.labels + tuple(shapes.labels[s] for s in alone),
        data={
            "source": tuple(source),
            "member_scores": tuple(member_scores),
            **{key: tuple(row[key] for row in rows) for key in _SHAPE_KEYS},
        },
    )


def _drop_confusions(fused: Detections, vocabularies: Mapping[str, frozenset[str]]) -> Detections:
    x1, y1, x2, y2 = (fused.xyxy[:, i] for i in range(4))
    area = np.maximum(x2 - x1, 1e-6) * np.maximum(y2 - y1, 1e-6)
    iw = np.clip(np.minimum(x2[:, None], x2[None]) - np.maximum(x1[:, None], x1[None]), 0, None)
    ih = np.clip(np.minimum(y2[:, None], y2[None]) - np.maximum(y1[:, None], y1[None]), 0, None)
    inside = iw * ih / area[:, None]  # [i, j]: the fraction of box i inside box j
    keep = np.ones(len(fused), dtype=bool)
    for i, source in enumerate(fused.data["source"]):
        if "," in source:  # seen by several members: not one member's confusion
            continue
        known = vocabularies.get(source, frozenset())
        for j in range(len(fused)):
            if (
                fused.scores[j] > fused.scores[i]
                and fused.labels[j] not in known
                and inside[i, j] >= CONFUSION_OVERLAP
            ):
                keep[i] = False
                break
    return fused[keep]


def _fuse_boxes(candidates: Detections, iou_threshold: float) -> Detections:
    """Greedy clusters of one label across members; one box per cluster.

    The best-scoring box seeds a cluster; other members' boxes of its label that
    overlap it join (one per member). The fused box is the score-weighted mean,
    its score the best member's (calibration made them comparable).
    """
    order = np.argsort(-candidates.scores, kind="stable")
    iou = box_iou(candidates.xyxy, candidates.xyxy)
    sources = candidates.data["source"]
    used = np.zeros(len(candidates), dtype=bool)
    boxes, scores, labels, source_out, member_scores = [], [], [], [], []
    for seed in order:
        if used[seed]:
            continue
        cluster = [int(seed)]
        members = {sources[seed]}
        for j in order:
            if used[j] or j == seed or sources[j] in members:
                continue
            if candidates.labels[j] == candidates.labels[seed] and iou[seed, j] >= iou_threshold:
                cluster.append(int(j))
                members.add(sources[j])
        used[cluster] = True
        weights = candidates.scores[cluster][:, None]
        boxes.append((candidates.xyxy[cluster] * weights).sum(0) / weights.sum())
        scores.append(candidates.scores[seed])
        labels.append(candidates.labels[seed])
        source_out.append(",".join(sources[i] for i in cluster))
        combined: dict[str, float] = {}
        for i in cluster:
            combined.update(candidates.data["member_scores"][i])
        member_scores.append(combined)
    return Detections(
        np.asarray(boxes, np.float32),
        np.asarray(scores, np.float32),
        tuple(labels),
        data={"source": tuple(source_out), "member_scores": tuple(member_scores)},
    )


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "fusion",
        FusedDetector,
        params=FusionParams,
        description="several detectors as one: calibrated scores, harmonised labels, fused boxes",
    )
