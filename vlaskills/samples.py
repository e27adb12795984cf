"""Real sample frames: a photo and an RGB-D frame with ground-truth depth, for warm-ups,
the sample camera, the demo and the benchmark.

Both come from the data files that ship in scikit-image's wheel, the only source of
real frames that needs neither git nor a download here: its coffee photo
(``skimage.data.coffee``) and the Middlebury 2014 motorcycle stereo pair
(``skimage.data.stereo_motorcycle``) with its disparity and calibration, from
which the depth is computed. scikit-image is imported on first use only; without
it a :class:`~vlaskills.failures.BackendError` says what to install.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np

from .failures import BackendError
from .hints import Hint
from .types import CameraIntrinsics, Frame

__all__ = [
    "HEIGHT",
    "MIDDLEBURY_CALIBRATION",
    "WIDTH",
    "middlebury_frame",
    "sample_frame",
    "sample_photo",
]

WIDTH, HEIGHT = 640, 480  # a common camera's size: the photo and frame are resized to it
# scikit-image's stereo_motorcycle() docstring, at its native 741x500:
# f (px), cx, cy, doffs (px), baseline (mm); depth_mm = f * baseline / (disparity + doffs)
MIDDLEBURY_CALIBRATION = (994.978, 311.193, 254.877, 31.086, 193.001)


def _skimage_data() -> Any:
    """``skimage.data``, or a clear error naming the package that provides the samples."""
    try:
        from skimage import data
    except ImportError as exc:
        raise BackendError(
            "the sample frames (coffee photo, Middlebury RGB-D) come from scikit-image's "
            "data files, and scikit-image is not installed",
            hints=[
                Hint.fix_setup(
                    "pip install scikit-image",
                    "install scikit-image (a dependency of vlaskills)",
                ),
            ],
        ) from exc
    return data


def _skimage_photo(name: str) -> np.ndarray:
    """RGB uint8 of scikit-image's ``data/<name>.png``, read in place where the wheel has
    it (the same pixels as ``skimage.data.<name>()``), else through ``skimage.data``."""
    import cv2

    spec = importlib.util.find_spec("skimage")  # finds the package without running it
    for folder in (spec.submodule_search_locations or []) if spec else []:
        bgr = cv2.imread(str(Path(folder) / "data" / f"{name}.png"), cv2.IMREAD_COLOR)
        if bgr is not None:
            return np.ascontiguousarray(bgr[:, :, ::-1])
    photo: np.ndarray = getattr(_skimage_data(), name)()
    return photo


def sample_photo(image: str | None = None) -> tuple[Frame, str]:
    """A real photo at 640x480 (RGB only) and where it came from: ``image`` (a file
    path), else scikit-image's coffee cup."""
    import cv2

    if image is not None:
        from .sources.files import read_image

        rgb, source = read_image(image), image
    else:
        rgb, source = _skimage_photo("coffee"), "scikit-image coffee.png"
    return Frame(rgb=cv2.resize(rgb, (WIDTH, HEIGHT), interpolation=cv2.INTER_AREA)), source


def middlebury_frame(size: tuple[int, int] | None = None) -> Frame:
    """The Middlebury 2014 motorcycle left view with ground-truth depth and intrinsics.

    Native 741x500 when ``size`` is None; else resized to ``size`` = (width, height)
    (colour INTER_AREA, depth nearest, intrinsics scaled). Depth is float32 metres,
    0 where the disparity is unknown (inf).
    """
    import cv2

    left, _, disparity = _skimage_data().stereo_motorcycle()
    f, cx, cy, doffs, baseline_mm = MIDDLEBURY_CALIBRATION
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(np.isfinite(disparity), f * baseline_mm / (disparity + doffs) / 1000, 0)
    depth = depth.astype(np.float32)
    h, w = left.shape[:2]
    k = CameraIntrinsics(f, f, cx, cy, w, h)
    rgb = np.ascontiguousarray(left)
    if size is not None and tuple(size) != (w, h):
        width, height = size
        k = k.scaled(width, height)
        rgb = cv2.resize(left, (width, height), interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth, (width, height), interpolation=cv2.INTER_NEAREST)
    return Frame(rgb=rgb, depth=depth, intrinsics=k)


def sample_frame() -> tuple[Frame, str]:
    """The Middlebury 2014 motorcycle frame (real RGB + ground-truth depth) at 640x480."""
    return middlebury_frame((WIDTH, HEIGHT)), "Middlebury 2014 motorcycle"
