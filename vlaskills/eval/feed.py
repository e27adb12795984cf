"""Feeding ground truth into the pipeline, so each stage can be measured on its own.

For a frame whose ``feed`` holds "boxes", the labelled boxes go through the
``annotations`` detector (score 1.0); with "masks", the labelled masks replace the
segmenter through the ``ground_truth`` segmenter registered here. Everything after
(text matching, grounding, colour verification, pose, grasp) runs unchanged.

The detector's vocabulary is the dataset's categories, as a closed-set detector's
would be: categories absent from the frame are listed with a zero-score box that
the evidence threshold always drops, so "the bottle" in a frame without bottles
is a miss, not an unknown word.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..config import override_config
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.boxes import box_iou
from ..plugins import Registry
from ..runtime import Perception
from ..types import Frame
from .cases import EvalFrame

__all__ = ["FrameRuntimes", "GroundTruthSegmenter", "GroundTruthSegmenterParams", "eval_registry"]

MATCH_IOU = 0.9  # a query box takes the labelled mask of the labelled box it overlaps this much


@dataclass(frozen=True)
class GroundTruthSegmenterParams:
    path: str = ""  # .npz with "boxes" (N, 4) float32 xyxy and "masks" (N, H, W) bool


class GroundTruthSegmenter:
    """Returns the labelled mask of the labelled box each query box matches (else empty)."""

    def __init__(
        self, params: GroundTruthSegmenterParams, models: ModelStore | None = None
    ) -> None:
        self.params = params
        self._boxes: np.ndarray | None = None
        self._masks: np.ndarray | None = None

    def load(self) -> None:
        if self._boxes is None:
            with np.load(self.params.path) as data:
                self._boxes, self._masks = data["boxes"], data["masks"]

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        self.load()
        assert self._boxes is not None and self._masks is not None
        out = np.zeros((len(xyxy), frame.height, frame.width), dtype=bool)
        if len(self._boxes) == 0 or len(xyxy) == 0:
            return out
        iou = box_iou(np.asarray(xyxy, np.float32), self._boxes)
        for i, row in enumerate(iou):
            best = int(np.argmax(row))
            if row[best] >= MATCH_IOU and self._masks[best].shape == out.shape[1:]:
                out[i] = self._masks[best]
        return out


@hookimpl
def register_segmenters(register: Any) -> None:
    register(
        "ground_truth",
        GroundTruthSegmenter,
        params=GroundTruthSegmenterParams,
        description="labelled masks from an .npz file (evaluation only)",
    )


def eval_registry() -> Registry:
    """The plugin registry plus the ``ground_truth`` segmenter."""
    import sys

    return Registry.discover(extra=[sys.modules[__name__]])


class FrameRuntimes:
    """Per-frame runtimes derived from one base runtime (loaded backends are shared)."""

    def __init__(self, base: Perception, workdir: Path) -> None:
        self.base = base
        self.workdir = workdir
        self._count = 0
        # built on the base, so every derived runtime shares them (and their caches)
        base.backend("text_matcher")
        base.backend("verifier")

    def for_frame(self, case: EvalFrame) -> Perception:
        overrides = list(case.overrides)
        self._count += 1
        stem = self.workdir / f"frame{self._count:05d}"
        if "boxes" in case.feed:
            present = {o.label for o in case.objects}
            rows = [{"label": o.label, "bbox": list(o.bbox), "score": 1.0} for o in case.objects]
            rows += [
                {"label": c.name, "bbox": [0.0, 0.0, 1.0, 1.0], "score": 0.0}
                for c in case.categories
                if c.name not in present
            ]
            path = stem.with_suffix(".boxes.json")
            path.write_text(json.dumps({"boxes": rows}))
            overrides += ["detector.backend=annotations", f"detector.annotations.path={path}"]
        labelled = [(o.bbox, o.mask) for o in case.objects if o.mask is not None]
        if "masks" in case.feed and labelled:
            path = stem.with_suffix(".masks.npz")
            boxes = np.array([box for box, _ in labelled], np.float32).reshape(-1, 4)
            np.savez(path, boxes=boxes, masks=np.stack([mask for _, mask in labelled]))
            overrides += ["segmenter.backend=ground_truth", f"segmenter.ground_truth.path={path}"]
        if not overrides:
            return self.base
        return self.base.derive(override_config(self.base.config, overrides))
