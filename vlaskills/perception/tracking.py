"""Track identity across frames: IoU + constant-velocity association, label-aware.

A :class:`Tracker` follows the detections of ONE camera stream. Each
:meth:`Tracker.update` takes a frame's boxes (pixels xyxy), labels and stamp
(integer nanoseconds) and returns one track id per detection, in the input order:

- every track predicts its box at the new stamp from a constant velocity of its
  centre (pixels per second, exponentially smoothed over its observations); the
  box keeps its last observed size. An observation whose box differs by more than
  ``STEADY_SIZE`` (15 %) in width or height from the track's steady size (that of
  its last velocity measurement) leaves the velocity as it was: a box that an
  occluder or the image border eats from one side moves its centre while the
  object does not, and coasting through the occlusion needs the object's own
  motion. ``RESCALE_AFTER`` (3) such observations in a row are a real change of
  scale (the object comes nearer): their size becomes the steady one;
- a detection may join a track of its label, or of another label at an extra
  ``label_change_cost`` (detectors flicker between labels of one object: a shape
  seen partly hidden reads "box" instead of "cylinder", a cat reads "dog" for a
  frame; ``math.inf``: strictly per label); the track's label is the one it was
  observed with most often; a pair also needs the detection to overlap
  the predicted box by ``min_iou`` or its centre to lie within ``max_distance``
  (growing by ``COAST_GROWTH``, 10 %, per frame a lost track went unseen: its
  prediction grows less certain)
  box sizes (sqrt(w h) of the predicted box) of the predicted centre; when both
  have a 3D centre (metres, any one frame, e.g. the camera optical frame), their
  depths (z) may differ by at most ``max_depth_gap_m`` — two objects of one class
  crossing in the image at different distances stay apart;
- among the admissible pairs the cheapest one-to-one assignment is taken
  (Hungarian, :func:`.assignment.min_cost_assignment`), cost
  ``(1 - IoU) + centre distance / box size`` (+ ``label_change_cost``);
- an unmatched detection starts a track with a new id.

States: a new track is *tentative*; it is *confirmed* after ``min_hits``
observations; a confirmed track that goes unseen is *lost* and keeps predicting
(coasting through an occlusion) for at most ``max_misses`` updates, then it is
deleted. A tentative track is deleted at its first miss, so a one-frame false
detection does not hold an id. Every detection gets an id, tentative ones too:
the id a detection gets on its first frame is the one it keeps.

Ids are plain integers counting up from 1 per tracker (``Detection2D.id`` "7"
is track 7; in the instance-mask image its pixels hold 7). They wrap after
``MAX_TRACK_ID`` (65535, the largest mono16 value), skipping ids still in use;
:meth:`Tracker.reset` (the ROS node: on deactivate) forgets every track and
starts again at 1. Face-neutral: no ROS, no I/O.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .assignment import min_cost_assignment
from .boxes import box_iou

__all__ = ["MAX_TRACK_ID", "Track", "TrackState", "Tracker", "TrackerParams"]

MAX_TRACK_ID = 65535  # ids fit a mono16 instance image; 0 is its background
_NO_MATCH = 1e6  # the cost of an inadmissible pair (never chosen)
STEADY_SIZE = 0.15  # relative change in box width or height beyond which no velocity is measured
RESCALE_AFTER = 3  # unsteady observations in a row that make their size the steady one
COAST_GROWTH = 0.1  # the centre gate's growth per missed frame


class TrackState(enum.Enum):
    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    LOST = "lost"


@dataclass(frozen=True)
class TrackerParams:
    """Association thresholds (the ROS node's ``tracking.*`` parameters)."""

    min_iou: float = 0.1  # overlap with the predicted box that admits a pair
    max_distance: float = 1.0  # or: centre within this many box sizes of the prediction
    max_depth_gap_m: float = 0.15  # with 3D centres on both sides: larger z gaps never pair
    min_hits: int = 2  # observations before a track is confirmed
    max_misses: int = 15  # updates a confirmed track survives unseen
    label_change_cost: float = 0.5  # added to a pair of different labels; inf: never pair
    velocity_smoothing: float = 0.5  # weight of the newest velocity measurement, (0, 1]

    def __post_init__(self) -> None:
        checks = {
            "min_iou": (0.0 <= self.min_iou <= 1.0, "a fraction in [0, 1]"),
            "max_distance": (
                math.isfinite(self.max_distance) and self.max_distance >= 0,
                "box sizes >= 0",
            ),
            "max_depth_gap_m": (self.max_depth_gap_m > 0, "metres > 0"),
            "min_hits": (self.min_hits >= 1, "at least 1"),
            "max_misses": (self.max_misses >= 0, "at least 0"),
            "label_change_cost": (self.label_change_cost >= 0, "a cost >= 0 (inf: never)"),
            "velocity_smoothing": (0.0 < self.velocity_smoothing <= 1.0, "a weight in (0, 1]"),
        }
        for name, (ok, expected) in checks.items():
            if not ok:
                raise ValueError(f"{name}: expected {expected}, got {getattr(self, name)}")


@dataclass(eq=False)
class Track:
    """One followed object. Box and centre in pixels, velocity in pixels per second."""

    id: int
    label: str  # the label observed most often (see ``labels``)
    centre: np.ndarray  # (2,) last observed box centre (u, v)
    size: np.ndarray  # (2,) last observed box width, height
    stamp_ns: int  # of the last observation
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(2))
    depth: float | None = None  # z of the last observed 3D centre, metres
    hits: int = 1
    misses: int = 0
    state: TrackState = TrackState.TENTATIVE
    labels: dict[str, int] = field(default_factory=dict)  # label → observations with it
    steady_size: np.ndarray | None = None  # box size at the last velocity measurement
    unsteady: int = 0  # observations in a row whose size differed from steady_size

    def observed_as(self, label: str) -> None:
        self.labels[label] = self.labels.get(label, 0) + 1
        # ties keep the current label: one odd frame does not rename a new track
        if self.labels[label] > self.labels.get(self.label, 0):
            self.label = label

    def predicted(self, stamp_ns: int) -> np.ndarray:
        """(4,) xyxy box at ``stamp_ns`` (no motion for an earlier or equal stamp)."""
        dt = max(stamp_ns - self.stamp_ns, 0) / 1e9
        centre = self.centre + self.velocity * dt
        half = self.size / 2
        return np.concatenate([centre - half, centre + half])


class Tracker:
    """Track ids for one camera stream's detections (see the module docstring)."""

    def __init__(self, params: TrackerParams | None = None) -> None:
        self.params = params or TrackerParams()
        self.tracks: list[Track] = []
        self._next_id = 1

    def reset(self) -> None:
        """Forget every track; ids start again at 1."""
        self.tracks = []
        self._next_id = 1

    def _new_id(self) -> int:
        used = {t.id for t in self.tracks}
        while self._next_id in used:
            self._next_id = self._next_id % MAX_TRACK_ID + 1
        new = self._next_id
        self._next_id = new % MAX_TRACK_ID + 1
        return new

    def _cost(
        self,
        track: Track,
        predicted: np.ndarray,
        iou: float,
        box: np.ndarray,
        label: str,
        depth: float | None,
    ) -> float:
        relabel = 0.0 if track.label == label else self.params.label_change_cost
        if not math.isfinite(relabel):
            return _NO_MATCH
        if track.depth is not None and depth is not None:
            if abs(track.depth - depth) > self.params.max_depth_gap_m:
                return _NO_MATCH
        scale = math.sqrt(max(float(track.size[0] * track.size[1]), 1.0))
        centre = (box[:2] + box[2:]) / 2
        distance = float(np.linalg.norm(centre - (predicted[:2] + predicted[2:]) / 2)) / scale
        gate = self.params.max_distance * (1.0 + COAST_GROWTH * track.misses)
        if iou < self.params.min_iou and distance > gate:
            return _NO_MATCH
        return (1.0 - iou) + distance + relabel

    def update(
        self,
        boxes: np.ndarray | Sequence[Sequence[float]],
        labels: Sequence[str],
        stamp_ns: int,
        depths: Sequence[float | None] | None = None,
    ) -> tuple[int, ...]:
        """One frame: (N, 4) xyxy pixel boxes, N labels, the frame's stamp (ns) and,
        optionally, N depths (z of each detection's 3D centre, metres; None: unknown).
        Returns N track ids, in the input order."""
        xyxy = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        n = len(xyxy)
        if len(labels) != n or (depths is not None and len(depths) != n):
            raise ValueError(f"update: expected {n} labels and depths, got {len(labels)}")
        zs: Sequence[float | None] = depths if depths is not None else [None] * n
        ids: list[int] = [0] * n
        matched_tracks: set[int] = set()
        if n and self.tracks:
            predicted = np.array([t.predicted(stamp_ns) for t in self.tracks])
            ious = box_iou(predicted, xyxy)
            cost = np.array(
                [
                    [
                        self._cost(t, predicted[i], float(ious[i, j]), xyxy[j], labels[j], zs[j])
                        for j in range(n)
                    ]
                    for i, t in enumerate(self.tracks)
                ]
            )
            rows, cols = min_cost_assignment(cost)
            for r, c in zip(rows, cols, strict=True):
                if cost[r, c] >= _NO_MATCH:
                    continue
                track = self.tracks[r]
                self._observe(track, xyxy[c], labels[c], zs[c], stamp_ns)
                ids[c] = track.id
                matched_tracks.add(r)
        survivors = []
        for index, track in enumerate(self.tracks):
            if index not in matched_tracks:
                track.misses += 1
                if track.state is TrackState.TENTATIVE or track.misses > self.params.max_misses:
                    continue
                track.state = TrackState.LOST
            survivors.append(track)
        self.tracks = survivors
        for j in range(n):
            if ids[j] == 0:
                box = xyxy[j]
                track = Track(
                    self._new_id(),
                    labels[j],
                    (box[:2] + box[2:]) / 2,
                    box[2:] - box[:2],
                    int(stamp_ns),
                    depth=zs[j],
                    labels={labels[j]: 1},
                )
                if self.params.min_hits <= 1:
                    track.state = TrackState.CONFIRMED
                self.tracks.append(track)
                ids[j] = track.id
        return tuple(ids)

    def _observe(
        self, track: Track, box: np.ndarray, label: str, depth: float | None, stamp_ns: int
    ) -> None:
        centre = (box[:2] + box[2:]) / 2
        size = box[2:] - box[:2]
        dt = (stamp_ns - track.stamp_ns) / 1e9
        reference = track.steady_size if track.steady_size is not None else track.size
        steady = bool(np.all(np.abs(size - reference) <= STEADY_SIZE * np.maximum(reference, 1)))
        track.unsteady = 0 if steady else track.unsteady + 1
        if track.unsteady >= RESCALE_AFTER:
            steady, track.unsteady = True, 0
        if steady:
            track.steady_size = size
        if dt > 0 and steady:
            measured = (centre - track.centre) / dt
            alpha = self.params.velocity_smoothing if track.hits > 1 else 1.0
            track.velocity = alpha * measured + (1 - alpha) * track.velocity
        track.centre, track.size = centre, size
        track.stamp_ns = max(track.stamp_ns, int(stamp_ns))
        if depth is not None:
            track.depth = depth
        track.observed_as(label)
        track.hits += 1
        track.misses = 0
        if track.hits >= self.params.min_hits:  # a lost track was confirmed: confirmed again
            track.state = TrackState.CONFIRMED

    def state_of(self, track_id: int) -> TrackState | None:
        """The state of track ``track_id``; None once it is deleted (or never was)."""
        return next((t.state for t in self.tracks if t.id == track_id), None)
