"""``annotations`` detector: boxes read from a labelled file instead of a model.

For evaluating the stages after detection (segmentation, pose, grounding,
grasp) on frames with ground-truth boxes, and for replaying an external
detector's output. The file is JSON::

    {"boxes": [{"label": "Box", "bbox": [x1, y1, x2, y2], "score": 0.9}, ...]}

with pixel xyxy boxes; ``score`` defaults to 1.0. The vocabulary is the set of
labels in the file.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import InputError
from ..hints import Hint
from ..hookspecs import hookimpl
from ..models import ModelStore
from ..timing import RunContext
from ..types import Detections


@dataclass(frozen=True)
class AnnotationsParams:
    path: str = ""  # the JSON file of labelled boxes
    labels: tuple[str, ...] = ()  # vocabulary beyond the labels in the file (a dataset's classes)


class AnnotationsDetector:
    def __init__(self, params: AnnotationsParams, models: ModelStore | None = None) -> None:
        self.params = params
        self._boxes: Detections | None = None
        self.vocabulary: tuple[str, ...] | None = ()
        if params.path:
            self.load()

    def load(self) -> None:
        if self._boxes is not None:
            return
        path = Path(self.params.path)
        try:
            rows = json.loads(path.read_text())["boxes"]
            xyxy = np.array([row["bbox"] for row in rows], dtype=np.float32).reshape(-1, 4)
            scores = np.array([float(row.get("score", 1.0)) for row in rows], dtype=np.float32)
            labels = tuple(str(row["label"]) for row in rows)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(
                f"detector.annotations.path: cannot read labelled boxes from {path}: {exc}",
                hints=[
                    Hint.fix_input(
                        'expected {"boxes": [{"label": ..., "bbox": [x1, y1, x2, y2]}]}',
                        "detector.annotations.path",
                    ),
                ],
            ) from exc
        self._boxes = Detections(xyxy, scores, labels)
        self.vocabulary = tuple(sorted(set(labels) | set(self.params.labels)))

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
    ) -> Detections:
        self.load()
        assert self._boxes is not None
        return self._boxes.only(prompts)


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "annotations",
        AnnotationsDetector,
        params=AnnotationsParams,
        description="labelled boxes from a JSON file (evaluation and replay)",
    )
