"""Calibration images for INT8 quantisation at ``models pull``: real photos, offline.

scikit-image ships its sample photos with the package, so calibration needs no
download. The frames a quantised model is scored on (eval/real: coffee,
astronaut, chelsea, the Middlebury left view) are among them, but the boxes
cropped from them are seeded random boxes, not the labelled ones; the rocket
photo and the Middlebury right view are seen only here.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

__all__ = ["calibration_crops", "calibration_frames"]

SEED = 20261221


def calibration_frames() -> list[np.ndarray]:
    """HxWx3 uint8 RGB photos: rocket, Middlebury right and left, coffee, astronaut, chelsea."""
    from skimage import data

    left, right, _ = data.stereo_motorcycle()
    return [data.rocket(), right, left, data.coffee(), data.astronaut(), data.chelsea()]


def calibration_crops(per_frame: int = 12, seed: int = SEED) -> Iterator[np.ndarray]:
    """Seeded random boxes of 4 %–60 % of each calibration frame's side, as RGB crops:
    objects from a bottle on a shelf to a cat filling the frame."""
    rng = np.random.default_rng(seed)
    for frame in calibration_frames():
        height, width = frame.shape[:2]
        for _ in range(per_frame):
            w = int(width * rng.uniform(0.04, 0.6))
            h = int(np.clip(w * rng.uniform(0.4, 2.5), 8, height))
            x = int(rng.integers(0, max(1, width - w)))
            y = int(rng.integers(0, max(1, height - h)))
            yield frame[y : y + h, x : x + max(w, 8)]
