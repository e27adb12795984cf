"""Model-free segmenters: ``depth`` (foreground by depth), ``grabcut`` (OpenCV) and ``box``.

``box`` is the last fallback: it always succeeds and never lies about shape
more than the box itself does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.masks import box_masks
from ..schema import doc
from ..types import Frame


class BoxSegmenter:
    """Each mask is its box."""

    def __init__(self, params: None = None, models: ModelStore | None = None) -> None:
        pass

    def load(self) -> None:
        pass

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        return box_masks(xyxy, frame.height, frame.width)


@dataclass(frozen=True)
class DepthSegmenterParams:
    min_tolerance: float = doc(0.03, help="the object's depth band is at least ±this", unit="m")
    mad_k: float = doc(3.0, help="band half-width in robust sigmas of the box centre's depth")
    core_fraction: float = doc(0.5, help="the central part of the box assumed to be on the object")
    supports: bool = doc(
        True, help="take the scene's support surfaces (tables, boards, walls) out of each box"
    )
    normal_tolerance_deg: float = doc(
        40.0, help="a support pixel's surface normal is within this of its plane's", unit="deg"
    )
    max_incidence_deg: float = doc(
        75.0, help="depth steps of surfaces seen more obliquely split solids", unit="deg"
    )


class DepthSegmenter:
    """The solid in each box, from depth.

    With ``supports`` (and intrinsics), the frame's support surfaces are found once
    (:func:`vlaskills.perception.support.find_supports`) and each box keeps the
    depth-connected piece under its central ``core_fraction`` once the support pixels,
    what lies beyond a support and the background past a depth jump are taken out
    (:func:`vlaskills.perception.depth_mask.solid_in_box`): a table running under a box
    seen obliquely is no part of it. Without supports (none found, or none asked for)
    the object's depth is the median over the core; pixels within max(min_tolerance,
    mad_k * 1.4826 * MAD) of it are kept, and only the connected component that covers
    the core survives. Without depth the masks are empty.
    """

    def __init__(self, params: DepthSegmenterParams, models: ModelStore | None = None) -> None:
        self.params = params

    def load(self) -> None:
        pass

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        masks = np.zeros((len(xyxy), frame.height, frame.width), dtype=bool)
        if frame.depth is None:
            return masks
        depth = frame.depth
        surfaces, noise = self._supports(frame) if len(xyxy) else ([], 0.0)
        for i, box in enumerate(np.asarray(xyxy, dtype=np.float32)):
            x1, y1 = max(int(np.floor(box[0])), 0), max(int(np.floor(box[1])), 0)
            x2 = min(int(np.ceil(box[2])), frame.width)
            y2 = min(int(np.ceil(box[3])), frame.height)
            h, w = y2 - y1, x2 - x1
            if h <= 0 or w <= 0:
                continue
            inset = (1 - self.params.core_fraction) / 2
            inner = (
                slice(int(h * inset), max(int(h * (1 - inset)), 1)),
                slice(int(w * inset), max(int(w * (1 - inset)), 1)),
            )
            if surfaces and frame.intrinsics is not None:
                from ..perception.depth_mask import DepthMaskParams, solid_in_box

                mask_params = DepthMaskParams(
                    normal_tolerance_deg=self.params.normal_tolerance_deg,
                    max_incidence_deg=self.params.max_incidence_deg,
                )
                solid = solid_in_box(
                    depth,
                    frame.intrinsics,
                    (x1, y1, x2, y2),
                    surfaces,
                    inner,
                    mask_params,
                    noise_at_1m=noise,
                )
                if solid.any():
                    masks[i, y1:y2, x1:x2] = solid
                    continue
            masks[i, y1:y2, x1:x2] = self._band(depth[y1:y2, x1:x2], inner)
        return masks

    def _supports(self, frame: Frame) -> tuple[list[Any], float]:
        """The frame's support surfaces and its depth sigma at 1 m (none when not asked)."""
        if not self.params.supports or frame.intrinsics is None or frame.depth is None:
            return [], 0.0
        from ..perception.support import depth_noise_at_1m, find_supports

        depth = np.asarray(frame.depth, np.float32)
        valid = np.isfinite(depth) & (depth > 0)
        surfaces = find_supports(depth, frame.intrinsics, valid=valid)
        noise = max((s.noise_at_1m_m for s in surfaces), default=0.0)
        return surfaces, min(max(noise, depth_noise_at_1m(depth, valid)), 0.01)

    def _band(self, patch: np.ndarray, inner: tuple[slice, slice]) -> np.ndarray:
        """The pixels at the core's depth (within the band), connected to the core."""
        import cv2

        empty = np.zeros(patch.shape, bool)
        core = patch[inner]
        core = core[np.isfinite(core) & (core > 0)]
        if core.size == 0:
            return empty
        center = float(np.median(core))
        mad = float(np.median(np.abs(core - center)))
        band = max(self.params.min_tolerance, self.params.mad_k * 1.4826 * mad)
        with np.errstate(invalid="ignore"):
            near = np.abs(patch - center) <= band
        count, labels = cv2.connectedComponents(near.astype(np.uint8), connectivity=4)
        if count <= 1:
            return empty
        votes = np.bincount(np.asarray(labels)[inner].ravel(), minlength=count)
        votes[0] = 0
        if votes.max() == 0:  # the core has no depth of its own: nothing to anchor on
            return empty
        return np.asarray(labels) == int(votes.argmax())


@dataclass(frozen=True)
class GrabCutParams:
    iterations: int = doc(3, help="GrabCut iterations")
    margin: float = doc(0.1, help="context around the box, as a fraction of its size per side")


class GrabCutSegmenter:
    """OpenCV GrabCut initialised with the box (colour-model based, no weights)."""

    def __init__(self, params: GrabCutParams, models: ModelStore | None = None) -> None:
        self.params = params

    def load(self) -> None:
        pass

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        import cv2

        masks = np.zeros((len(xyxy), frame.height, frame.width), dtype=bool)
        bgr = np.ascontiguousarray(frame.rgb[:, :, ::-1])
        for i, (x1, y1, x2, y2) in enumerate(np.asarray(xyxy, dtype=np.float32)):
            mx, my = (x2 - x1) * self.params.margin, (y2 - y1) * self.params.margin
            cx1, cy1 = max(0, int(x1 - mx)), max(0, int(y1 - my))
            cx2 = min(frame.width, int(np.ceil(x2 + mx)))
            cy2 = min(frame.height, int(np.ceil(y2 + my)))
            rect = (int(x1) - cx1, int(y1) - cy1, int(x2 - x1), int(y2 - y1))
            if rect[2] < 2 or rect[3] < 2:
                continue
            crop = bgr[cy1:cy2, cx1:cx2]
            label = np.zeros(crop.shape[:2], np.uint8)
            bg, fg = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
            try:
                cv2.grabCut(
                    crop, label, rect, bg, fg, self.params.iterations, cv2.GC_INIT_WITH_RECT
                )
            except cv2.error:  # degenerate colour models (e.g. a flat crop): no mask
                continue
            masks[i, cy1:cy2, cx1:cx2] = (label == cv2.GC_FGD) | (label == cv2.GC_PR_FGD)
        return masks & box_masks(xyxy, frame.height, frame.width)


@hookimpl
def register_segmenters(register: Any) -> None:
    register("box", BoxSegmenter, description="the box itself (always available fallback)")
    register(
        "depth",
        DepthSegmenter,
        params=DepthSegmenterParams,
        description="the solid in the box, support surfaces taken out (needs depth)",
    )
    register(
        "grabcut", GrabCutSegmenter, params=GrabCutParams, description="OpenCV GrabCut in the box"
    )
