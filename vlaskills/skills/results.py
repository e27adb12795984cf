"""What skills return: located objects and the answer to a find (typed, JSON at the edge)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..failures import SkillFailure
from ..perception.masks import mask_area, mask_centroid
from ..perception.query_parser import ParsedQuery
from ..perception.relations import Placed
from ..types import Detections, Frame, Pose6D, TextMatch

__all__ = ["FindResult", "FoundObject", "Grounding"]


@dataclass(frozen=True, eq=False)
class FoundObject:
    """One located object. bbox: pixel xyxy; mask: HxW bool (not serialised).

    ``pose``: its 6D pose when it was placed with depth; else ``pose_failure`` says why
    it has none (DEPTH_INVALID, NO_CAMERA_INFO, ...), so no step estimates it twice.
    """

    bbox: tuple[float, float, float, float]
    score: float
    label: str
    query: str
    mask: np.ndarray
    mask_source: str  # the segmenter that produced the mask ("box" after a fallback)
    pose: Pose6D | None = None
    pose_failure: SkillFailure | None = None

    @property
    def mask_area(self) -> int:
        return mask_area(self.mask)

    @property
    def mask_centroid(self) -> tuple[float, float] | None:
        return mask_centroid(self.mask)

    def placed(self) -> Placed:
        pose = self.pose
        return Placed(
            self.bbox,
            self.mask_area,
            None if pose is None else pose.position,
            None if pose is None else pose.extents,
        )

    def evidence(self) -> dict[str, object]:
        """A JSON-ready summary for failure evidence."""
        out: dict[str, object] = {
            "label": self.label,
            "score": round(self.score, 3),
            "bbox": [round(v, 1) for v in self.bbox],
        }
        if self.pose is not None:
            out["position"] = [round(v, 3) for v in self.pose.position]
        return out


@dataclass(frozen=True)
class Grounding:
    """How an attributed or relational query picked its target."""

    parsed: ParsedQuery
    steps: tuple[str, ...]  # each constraint applied, in order, with what it kept
    unevaluated: tuple[str, ...]  # constraints that could not be applied, and why


@dataclass(frozen=True, eq=False)
class FindResult:
    """The chosen target, the ranked candidates (target first) and how the query was read."""

    query: str
    target: FoundObject
    candidates: tuple[FoundObject, ...]
    label_matches: tuple[TextMatch, ...]
    seen: Detections  # everything above the evidence threshold, any label
    frame_id: str
    stamp_ns: int  # the frame's capture time (exact nanoseconds)
    source: str = ""  # which image (Frame.source)
    pose_failure: SkillFailure | None = None  # why there is no pose although depth was given
    grounding: Grounding | None = None

    @classmethod
    def chosen(
        cls,
        query: str,
        candidates: Sequence[FoundObject],
        matches: tuple[TextMatch, ...],
        seen: Detections,
        frame: Frame,
        grounding: Grounding | None = None,
    ) -> FindResult:
        """The result whose target is ``candidates[0]`` (its pose failure is the result's)."""
        target = candidates[0]
        return cls(
            query,
            target,
            tuple(candidates),
            matches,
            seen,
            frame.frame_id,
            frame.stamp_ns,
            frame.source,
            target.pose_failure,
            grounding,
        )

    @property
    def stamp(self) -> float:
        """The capture time in seconds (contract v1's ``stamp``)."""
        return self.stamp_ns / 1e9
