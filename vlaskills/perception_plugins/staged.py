"""``detect()`` for detectors built as preprocess → forward → decode.

The three stages are timed separately (``vlaskills bench`` reports them) and a
closed-vocabulary detector's ``prompts`` select labels afterwards.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..timing import RunContext
from ..types import Detections

__all__ = ["StagedDetector"]


class StagedDetector:
    """Mixin: subclasses provide ``load``, ``preprocess``, ``forward`` and ``decode``."""

    def load(self) -> None:
        raise NotImplementedError

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def forward(self, tensor: np.ndarray) -> Any:
        raise NotImplementedError

    def decode(self, outputs: Any, width: int, height: int) -> Detections:
        raise NotImplementedError

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
    ) -> Detections:
        timings = timings or RunContext()
        self.load()
        with timings.stage("preprocess"):
            tensor = self.preprocess(rgb)
        with timings.stage("model"):
            outputs = self.forward(tensor)
        with timings.stage("decode"):
            detections = self.decode(outputs, rgb.shape[1], rgb.shape[0])
        return detections.only(prompts)
