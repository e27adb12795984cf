"""The four backend roles, as small protocols.

Skills ask for a role ("a detector"), never a concrete model; the config
decides which registered backend plays it. Constructing a backend is cheap and
never loads weights: ``load()`` (or first use) does, so ``vlaskills plugins``
and tree drawing work without models present.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Sequence
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np

from .timing import RunContext
from .types import Detections, Frame, TextMatch

__all__ = ["Detector", "Role", "Segmenter", "TextMatcher", "Verifier", "detect_frame"]


class Role(StrEnum):
    DETECTOR = "detector"
    SEGMENTER = "segmenter"
    VERIFIER = "verifier"
    TEXT_MATCHER = "text_matcher"


@runtime_checkable
class Detector(Protocol):
    """Finds objects in an RGB image.

    ``vocabulary`` is the closed label set, or None for an open-vocabulary
    detector that accepts free-text prompts in ``detect(..., prompts=...)``.

    A detector that needs more than colour (depth, intrinsics: the ``depth_objects``
    detector) declares an optional keyword ``frame: Frame | None = None`` in its
    ``detect``; callers run detectors through :func:`detect_frame`, which passes the
    whole frame to such a detector and only the RGB image to the others.
    """

    vocabulary: tuple[str, ...] | None

    def load(self) -> None: ...

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
    ) -> Detections:
        """rgb: HxWx3 uint8. Returns candidates in pixel xyxy, scores in [0, 1].

        Score thresholding and NMS are applied by the caller (the perception
        core) so that they behave the same for every backend; a backend may
        pre-filter with a lower candidate threshold of its own.
        """
        ...


@runtime_checkable
class Segmenter(Protocol):
    """Turns boxes into masks."""

    def load(self) -> None: ...

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        """xyxy: (N, 4) pixels. Returns (N, H, W) bool masks, each inside its box."""
        ...


@runtime_checkable
class TextMatcher(Protocol):
    """Maps a user's words onto a closed-set detector's labels."""

    def load(self) -> None: ...

    def match(self, query: str, vocabulary: Sequence[str]) -> tuple[TextMatch, ...]:
        """Every label that the query may mean, best first; empty when none does."""
        ...


@runtime_checkable
class Verifier(Protocol):
    """Scores an object crop against contrasting text prompts."""

    def load(self) -> None: ...

    def score(
        self, frame: Frame, xyxy: np.ndarray, mask: np.ndarray | None, prompts: Sequence[str]
    ) -> np.ndarray:
        """Returns (P,) probabilities over ``prompts`` (they sum to 1)."""
        ...


@functools.cache
def _takes_frame(kind: type) -> bool:
    detect = getattr(kind, "detect", None)
    if detect is None:
        return False
    try:
        parameters = inspect.signature(detect).parameters
    except (TypeError, ValueError):
        return False
    return "frame" in parameters or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()
    )


def detect_frame(
    detector: Detector,
    frame: Frame,
    *,
    prompts: Sequence[str] | None = None,
    timings: RunContext | None = None,
) -> Detections:
    """``detector.detect`` on ``frame``: the whole frame (depth, intrinsics) to a detector
    whose ``detect`` takes a ``frame`` keyword, only ``frame.rgb`` to the others."""
    extra: dict[str, object] = {} if prompts is None else {"prompts": prompts}
    if _takes_frame(type(detector)):
        extra["frame"] = frame
    return detector.detect(frame.rgb, timings=timings, **extra)  # type: ignore[arg-type]
