"""``sam_onnx`` segmenter: Segment Anything (or MobileSAM/EfficientSAM) as two ONNX files.

Two phases, as ``SamPredictor``: the image encoder runs once per frame (the
embedding is cached, keyed by the frame's identity), the prompt decoder runs
for every box. Both follow segment-anything's own code:

- ``ResizeLongestSide(1024)``: ``scale = 1024 / max(h, w)``, new size
  ``int(h * scale + 0.5), int(w * scale + 0.5)``, PIL bilinear;
- encoder input, by the export's rank: ``[1, 3, 1024, 1024]`` normalised
  with SAM's pixel mean/std and zero-padded at the bottom/right (the plain
  ``image_encoder`` export), or ``[H', W', 3]`` resized 0-255 pixels (encoders
  exported with their pre-processing inside, e.g. samexporter's);
- prompts in the 1024 frame: ``x * new_w / w``, ``y * new_h / h``; a box is
  two corner points labelled 2 and 3; points alone get the padding point
  ``(0, 0)`` labelled -1, as SAM's prompt encoder adds;
- the official decoder export (``scripts/export_onnx_model.py``) returns 4
  masks: index 0 is the single-mask output, 1-3 the multimask outputs, one of
  which is chosen by predicted IoU when multimask is on;
- masks come from ``low_res_masks`` (256x256 logits) upscaled here: bilinear to
  1024x1024, cropped to the resized image, bilinear to the original size,
  thresholded at ``mask_threshold`` (``mask_source: masks`` uses the export's
  own upscaled output instead; its crop size is frozen at export time to the
  dummy image's aspect ratio, so other ratios come out distorted).

All boxes of a frame go through the decoder in one run when the export's
prompt axis (``point_coords`` axis 0) is dynamic; the official export fixes it
to 1, and then boxes run one after another against the same embedding.
"""

from __future__ import annotations

import logging
import zlib
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..hookspecs import hookimpl
from ..models import ModelStore
from ..perception.masks import box_masks
from ..types import Frame
from .onnx_session import OnnxModel, RuntimeParams, load_onnx_model
from .onnx_signatures import SIGNATURES, compare, require
from .pil_resize import pil_resize

__all__ = [
    "SamOnnx",
    "SamOnnxParams",
    "apply_coords",
    "box_prompts",
    "point_prompts",
    "preprocess_shape",
    "select_masks",
    "upscale_masks",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SamOnnxParams:
    encoder_path: str = ""  # image encoder .onnx
    decoder_path: str = ""  # prompt decoder .onnx (the official export's signature)
    image_size: int = 1024  # the encoder's input side
    pixel_mean: tuple[float, ...] = (123.675, 116.28, 103.53)  # SAM's, on 0-255 RGB
    pixel_std: tuple[float, ...] = (58.395, 57.12, 57.375)
    mask_threshold: float = 0.0  # on mask logits (SAM's mask_threshold)
    box_multimask: bool = False  # boxes: the single-mask output, as SamPredictor advises
    point_multimask: bool = True  # points are ambiguous: best of 3 by predicted IoU
    mask_source: str = "low_res"  # low_res: upscale low_res_masks here; masks: the export's
    clip_to_box: bool = True  # drop mask pixels outside the prompt box
    cached_frames: int = 1  # embeddings kept (most recent frames)
    runtime: RuntimeParams = field(default_factory=RuntimeParams)

    def __post_init__(self) -> None:
        if self.mask_source not in ("low_res", "masks"):
            raise ValueError(f"mask_source: expected low_res or masks, got {self.mask_source!r}")
        if len(self.pixel_mean) != 3 or len(self.pixel_std) != 3:
            raise ValueError("pixel_mean and pixel_std: expected 3 values (R, G, B)")
        if self.cached_frames < 1:
            raise ValueError(f"cached_frames: expected >= 1, got {self.cached_frames}")


def preprocess_shape(height: int, width: int, long_side: int = 1024) -> tuple[int, int]:
    """ResizeLongestSide.get_preprocess_shape: (new height, new width)."""
    scale = long_side * 1.0 / max(height, width)
    return int(height * scale + 0.5), int(width * scale + 0.5)


def apply_coords(
    coords: np.ndarray, original: tuple[int, int], long_side: int = 1024
) -> np.ndarray:
    """(..., 2) pixel x, y in the ``original`` (h, w) image → the encoder's 1024 frame."""
    new_h, new_w = preprocess_shape(original[0], original[1], long_side)
    out = np.array(coords, dtype=np.float64)
    out[..., 0] *= new_w / original[1]
    out[..., 1] *= new_h / original[0]
    return out.astype(np.float32)


def box_prompts(
    xyxy: np.ndarray, original: tuple[int, int], long_side: int = 1024
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4) pixel boxes → point_coords (N, 2, 2) and point_labels (N, 2) = [2, 3]."""
    corners = apply_coords(np.asarray(xyxy, np.float32).reshape(-1, 2, 2), original, long_side)
    labels = np.tile(np.array([[2.0, 3.0]], np.float32), (len(corners), 1))
    return corners, labels


def point_prompts(
    points: np.ndarray, labels: np.ndarray, original: tuple[int, int], long_side: int = 1024
) -> tuple[np.ndarray, np.ndarray]:
    """(P, 2) pixel points, (P,) labels (1 fg, 0 bg) → (1, P+1, 2), (1, P+1) with the pad point."""
    coords = np.concatenate([np.asarray(points, np.float32).reshape(-1, 2), [[0.0, 0.0]]])
    labels = np.concatenate([np.asarray(labels, np.float32).ravel(), [-1.0]])
    return apply_coords(coords, original, long_side)[None], labels[None].astype(np.float32)


def upscale_masks(
    low_res: np.ndarray, original: tuple[int, int], long_side: int = 1024
) -> np.ndarray:
    """(B, C, 256, 256) logits → (B, C, h, w) logits, as Sam.postprocess_masks does.

    Bilinear (align_corners=False: OpenCV's INTER_LINEAR samples the same
    half-pixel grid) to long_side², crop to the resized image, bilinear to (h, w).
    """
    import cv2

    new_h, new_w = preprocess_shape(original[0], original[1], long_side)
    b, c = low_res.shape[:2]
    out = np.empty((b, c, original[0], original[1]), dtype=np.float32)
    for i in range(b):
        for j in range(c):
            big = cv2.resize(low_res[i, j].astype(np.float32), (long_side, long_side),
                             interpolation=cv2.INTER_LINEAR)  # fmt: skip
            out[i, j] = cv2.resize(big[:new_h, :new_w], (original[1], original[0]),
                                   interpolation=cv2.INTER_LINEAR)  # fmt: skip
    return out


def select_masks(
    masks: np.ndarray, iou: np.ndarray, multimask: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(B, C, H, W), (B, C) → the chosen (B, H, W) logits and (B,) predicted IoU.

    With 4 outputs: multimask picks the best of 1-3 by IoU, else output 0 (the
    single-mask token); exports with 1 output (return_single_mask) give it.
    """
    b, c = iou.shape
    if c == 1:
        chosen = np.zeros(b, dtype=np.int64)
    elif multimask:
        first = 1 if c == 4 else 0
        chosen = first + np.argmax(iou[:, first:], axis=1)
    else:
        chosen = np.zeros(b, dtype=np.int64)
    rows = np.arange(b)
    return masks[rows, chosen], iou[rows, chosen]


class SamOnnx:
    """Segmenter: one encoder run per frame, one decoder run per frame's boxes (or per box)."""

    def __init__(self, params: SamOnnxParams, models: ModelStore | None = None) -> None:
        self.params = params
        self._encoder: OnnxModel | None = None
        self._decoder: OnnxModel | None = None
        self._hwc = False
        self._batched = False
        self._embeddings: OrderedDict[tuple[Any, ...], tuple[Frame, np.ndarray]] = OrderedDict()
        self.encoder_runs = 0  # counts, for tests and the bench
        self.decoder_runs = 0

    def load(self) -> None:
        if self._decoder is not None:
            return
        runtime = self.params.runtime
        encoder = load_onnx_model(self.params.encoder_path, runtime,
                                  key="segmenter.sam_onnx.encoder_path")  # fmt: skip
        decoder = load_onnx_model(self.params.decoder_path, runtime,
                                  key="segmenter.sam_onnx.decoder_path")  # fmt: skip
        ins, outs = list(encoder.inputs.values()), list(encoder.outputs.values())
        self._hwc = not compare(SIGNATURES["sam_onnx.encoder_hwc"], ins, outs)
        if not self._hwc:
            require("sam_onnx.encoder", ins, outs, str(encoder.path))
        require("sam_onnx.decoder", list(decoder.inputs.values()),
                list(decoder.outputs.values()), str(decoder.path))  # fmt: skip
        self._batched = decoder.inputs["point_coords"].static_dim(0) is None
        log.info("%s: %s", decoder.path.name, "all boxes of a frame in one run" if self._batched
                 else "prompt axis fixed to 1: one run per box")  # fmt: skip
        self._encoder, self._decoder = encoder, decoder
        if runtime.warmup_runs:
            blank = np.zeros((480, 640, 3), np.uint8)
            embedding = self._encode(blank)
            coords, labels = box_prompts(np.array([[100, 100, 300, 300]]), (480, 640))
            self._decode(embedding, coords[:1], labels[:1], (480, 640))
            self.encoder_runs = self.decoder_runs = 0

    # -- the two phases --

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 → the encoder's input (see the module docstring for both layouts)."""
        side = self.params.image_size
        new_h, new_w = preprocess_shape(rgb.shape[0], rgb.shape[1], side)
        resized = pil_resize(rgb, new_w, new_h, "bilinear").astype(np.float32)
        if self._hwc:
            return resized
        mean = np.asarray(self.params.pixel_mean, np.float32)
        std = np.asarray(self.params.pixel_std, np.float32)
        padded = np.zeros((side, side, 3), np.float32)
        padded[:new_h, :new_w] = (resized - mean) / std
        return np.ascontiguousarray(padded.transpose(2, 0, 1)[None])

    def _encode(self, rgb: np.ndarray) -> np.ndarray:
        assert self._encoder is not None
        self.encoder_runs += 1
        name = next(iter(self._encoder.inputs))
        return next(iter(self._encoder.run({name: self.preprocess(rgb)}).values()))

    def embedding(self, frame: Frame) -> np.ndarray:
        """The frame's (1, 256, 64, 64) embedding, computed once per frame.

        The key is the frame's identity: its rgb array object, stamp, frame_id
        and a checksum of a pixel sample (a camera driver reusing its buffer
        for the next image changes the checksum).
        """
        self.load()
        rgb = frame.rgb
        key = (id(rgb), rgb.shape, frame.stamp, frame.frame_id,
               zlib.crc32(np.ascontiguousarray(rgb[::17, ::13]).tobytes()))  # fmt: skip
        cached = self._embeddings.get(key)
        if cached is not None and cached[0].rgb is rgb:
            self._embeddings.move_to_end(key)
            return cached[1]
        embedding = self._encode(rgb)
        self._embeddings[key] = (frame, embedding)  # holding the frame keeps id(rgb) unique
        while len(self._embeddings) > self.params.cached_frames:
            self._embeddings.popitem(last=False)
        return embedding

    def _decode(
        self, embedding: np.ndarray, coords: np.ndarray, labels: np.ndarray, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Prompts (B, P, 2), (B, P) → mask logits (B, C, h', w') and IoU (B, C).

        The logits are ``low_res_masks`` (256x256) or, with ``mask_source:
        masks``, the export's own full-size ``masks``.
        """
        assert self._decoder is not None
        wanted = "low_res_masks" if self.params.mask_source == "low_res" else "masks"
        n = len(coords)
        batches = [slice(0, n)] if self._batched else [slice(i, i + 1) for i in range(n)]
        masks, ious = [], []
        for part in batches:
            feeds = {
                "image_embeddings": embedding,
                "point_coords": coords[part],
                "point_labels": labels[part],
                # no previous mask: SAM broadcasts this one dense prompt over the prompt batch
                "mask_input": np.zeros((1, 1, 256, 256), np.float32),
                "has_mask_input": np.zeros(1, np.float32),
                "orig_im_size": np.array(size, np.float32),
            }
            out = self._decoder.run(feeds, [wanted, "iou_predictions"])
            self.decoder_runs += 1
            masks.append(out[wanted])
            ious.append(out["iou_predictions"])
        return np.concatenate(masks), np.concatenate(ious)

    def _masks(
        self, logits: np.ndarray, iou: np.ndarray, multimask: bool, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Choose one mask per prompt, then upscale only that one: (B, h, w) bool, (B,) IoU."""
        chosen, score = select_masks(logits, iou, multimask)
        if self.params.mask_source == "low_res":
            chosen = upscale_masks(chosen[:, None], size, self.params.image_size)[:, 0]
        return chosen > self.params.mask_threshold, score

    def segment(self, frame: Frame, xyxy: np.ndarray) -> np.ndarray:
        """(N, 4) pixel boxes → (N, H, W) bool masks."""
        boxes = np.asarray(xyxy, np.float32).reshape(-1, 4)
        size = (frame.height, frame.width)
        if len(boxes) == 0:
            return np.zeros((0, *size), dtype=bool)
        embedding = self.embedding(frame)
        coords, labels = box_prompts(boxes, size, self.params.image_size)
        logits, iou = self._decode(embedding, coords, labels, size)
        masks, _ = self._masks(logits, iou, self.params.box_multimask, size)
        if self.params.clip_to_box:
            masks &= box_masks(boxes, *size)
        return masks

    def segment_points(
        self, frame: Frame, points: np.ndarray, labels: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """One object from (P, 2) pixel points with (P,) labels (1 foreground, 0 background).

        Returns the (H, W) bool mask and its predicted IoU.
        """
        size = (frame.height, frame.width)
        embedding = self.embedding(frame)
        coords, point_labels = point_prompts(points, labels, size, self.params.image_size)
        logits, iou = self._decode(embedding, coords, point_labels, size)
        masks, score = self._masks(logits, iou, self.params.point_multimask, size)
        return masks[0], float(score[0])


@hookimpl
def register_segmenters(register: Any) -> None:
    register(
        "sam_onnx",
        SamOnnx,
        params=SamOnnxParams,
        description="Segment Anything encoder + prompt decoder ONNX exports (your weights)",
    )
