"""What an evaluation frame holds: the frame, its labelled objects and its queries.

Units and frames: boxes are pixel xyxy; masks (H, W) bool; positions metres in the
camera optical frame of the frame (REP-103); orientations quaternions xyzw.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..types import Frame

__all__ = ["FEEDS", "SHAPES", "Category", "EvalFrame", "ObjectTruth", "PoseTruth", "QueryCase"]

SHAPES = ("box", "cylinder", "sphere", "other")
FEEDS = ("boxes", "masks")  # ground truth that can replace the detector / the segmenter


@dataclass(frozen=True)
class Category:
    """An object class of the dataset, by name.

    Which detector labels count as this class is not part of the dataset: the
    text matcher decides (its non-weak matches of the name on the detector's
    vocabulary), the same mapping the skills use. Older annotation files may
    still carry a "detector_labels" field per category; it is read and ignored.
    """

    name: str


@dataclass(frozen=True)
class PoseTruth:
    """An object's ground-truth 6D pose and shape.

    position: the volumetric centre. orientation: the object's own axes; a
    cylinder's axis and a box's third edge are its local z. dimensions: full sizes
    along local x, y, z (a cylinder: 2r, 2r, height; a sphere: 2r, 2r, 2r).
    visible_centroid: the mean of the exact visible surface points, which is what
    :func:`vlaskills.perception.geometry.estimate_pose` estimates (None if unknown).
    """

    shape: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    dimensions: tuple[float, float, float]
    visible_centroid: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise ValueError(f"shape: expected one of {SHAPES}, got {self.shape!r}")


@dataclass(frozen=True, eq=False)
class ObjectTruth:
    """One labelled object. id: unique in its frame; bbox: the visible extent (xyxy px)."""

    id: int
    label: str
    bbox: tuple[float, float, float, float]
    mask: np.ndarray | None = None  # (H, W) bool visible pixels
    colour: str | None = None  # a basic colour term, when labelled
    pose: PoseTruth | None = None
    occlusion: float | None = None  # fraction of the silhouette hidden by other objects

    @property
    def centre_uv(self) -> tuple[float, float]:
        x1, y1, x2, y2 = self.bbox
        return (x1 + x2) / 2, (y1 + y2) / 2

    @property
    def distance(self) -> float | None:
        """Metres from the camera centre to the volumetric centre, when the pose is known."""
        return None if self.pose is None else float(np.linalg.norm(self.pose.position))


@dataclass(frozen=True)
class QueryCase:
    """A query and its expected answer: one of ``targets`` (object ids) or a failure code.

    Exactly one of ``targets`` and ``failures`` is non-empty. skill: a name from
    :data:`vlaskills.skills.registry.SKILLS`. kind: a free tag for grouping results
    ("colour", "relation", ...).
    """

    query: str
    targets: tuple[int, ...] = ()
    failures: tuple[str, ...] = ()
    skill: str = "find_object"
    kind: str = "query"

    def __post_init__(self) -> None:
        if bool(self.targets) == bool(self.failures):
            raise ValueError(
                f"query {self.query!r}: expected either target ids or failure codes, "
                f"got targets={self.targets} failures={self.failures}"
            )


@dataclass(frozen=True, eq=False)
class EvalFrame:
    """One frame to evaluate, with everything known about it.

    The frame itself says which image it is and when (``frame.source``,
    ``frame.stamp_ns``); ``name`` is the dataset's name for the case, which reports use.
    feed: ground truth that replaces pipeline stages for the queries ("boxes": the
    labelled boxes through the ``annotations`` detector; "masks": the labelled masks
    instead of the segmenter). measure_detection: score the configured detector's
    boxes against the labels. overrides: ``key=value`` config overrides for this frame.
    tags: what the frame varies (source, layout, noise, clutter, ...), for grouping.
    """

    name: str
    frame: Frame
    objects: tuple[ObjectTruth, ...]
    queries: tuple[QueryCase, ...] = ()
    categories: tuple[Category, ...] = ()
    feed: frozenset[str] = frozenset()
    measure_detection: bool = False
    overrides: tuple[str, ...] = ()
    tags: Mapping[str, str | float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = set(self.feed) - set(FEEDS)
        if unknown:
            raise ValueError(f"feed: expected a subset of {FEEDS}, got {sorted(unknown)}")
        ids = [o.id for o in self.objects]
        if len(set(ids)) != len(ids):
            raise ValueError(f"frame {self.name}: object ids must be unique, got {ids}")
        known = set(ids)
        for case in self.queries:
            missing = set(case.targets) - known
            if missing:
                raise ValueError(
                    f"frame {self.name}: query {case.query!r} names unknown objects "
                    f"{sorted(missing)}"
                )

    def object(self, object_id: int) -> ObjectTruth:
        return next(o for o in self.objects if o.id == object_id)

    def category(self, name: str) -> Category:
        return next((c for c in self.categories if c.name == name), Category(name))
