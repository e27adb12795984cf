"""``grounding_dino_onnx`` detector: open-vocabulary detection from the common ONNX export.

The export (GroundingDINO's ``export_onnx.py`` and its derivatives) takes

- ``img`` (or ``image``/``samples``) ``[B, 3, H, W]`` float32, ImageNet-normalised RGB;
- ``input_ids``, ``position_ids``, ``token_type_ids`` ``[B, T]`` int64;
- ``attention_mask`` ``[B, T]`` bool and ``text_token_mask`` ``[B, T, T]`` bool;

and returns ``logits`` ``[B, 900, 256]`` (raw, per query and text token) and
``boxes`` ``[B, 900, 4]`` (normalised cx, cy, w, h). The text inputs come from
:mod:`.grounding_text`; the image is resized as the original's
``RandomResize([800], max_size=1333)`` (shorter side 800, longer at most
1333; PIL bilinear), or stretched to the export's size when its H and W are fixed.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..hookspecs import hookimpl
from ..models import ModelStore
from ..timing import RunContext
from ..types import Detections
from .grounding_text import (
    MAX_TEXT_LEN,
    CaptionTokens,
    GroundedPhrases,
    assign_phrases,
    load_bert_tokenizer,
    tokenize_caption,
)
from .onnx_session import OnnxModel, RuntimeParams, load_onnx_model
from .onnx_signatures import require
from .pil_resize import pil_resize

__all__ = ["GroundingDinoOnnx", "GroundingDinoOnnxParams", "resized_size"]

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)
_IMAGE_INPUTS = ("img", "image", "samples")
_MAX_CACHED_PROMPTS = 32


@dataclass(frozen=True)
class GroundingDinoOnnxParams:
    model_path: str = ""  # the exported groundingdino .onnx
    tokenizer: str = ""  # a BERT uncased tokenizer.json or vocab.txt; default: vocab_model's
    vocab_model: str = "all_minilm_l6_v2"  # model-registry name whose vocab.txt is BERT uncased
    # the original demo's thresholds: a query is kept when its best token probability
    # exceeds box_threshold; its phrase is the tokens above text_threshold
    box_threshold: float = 0.35
    text_threshold: float = 0.25
    shorter_side: int = 800  # resize: shorter side to this ...
    max_size: int = 1333  # ... unless the longer side would exceed this
    max_text_len: int = MAX_TEXT_LEN  # the model's text length (logits' last axis)
    runtime: RuntimeParams = field(default_factory=RuntimeParams)

    def __post_init__(self) -> None:
        for name in ("box_threshold", "text_threshold"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ValueError(f"{name}: expected a probability in [0, 1), got {value}")
        if self.shorter_side <= 0 or self.max_size < self.shorter_side:
            raise ValueError("shorter_side and max_size: expected 0 < shorter_side <= max_size")


def resized_size(height: int, width: int, size: int = 800, max_size: int = 1333) -> tuple[int, int]:
    """The original ``get_size_with_aspect_ratio``: (new height, new width)."""
    small, large = float(min(height, width)), float(max(height, width))
    if large / small * size > max_size:
        size = int(round(max_size * small / large))
    if (width <= height and width == size) or (height <= width and height == size):
        return height, width
    if width < height:
        return int(size * height / width), size
    return size, int(size * width / height)


class GroundingDinoOnnx:
    """Open-vocabulary detector (``vocabulary`` is None): labels are the prompts."""

    vocabulary: tuple[str, ...] | None = None

    def __init__(self, params: GroundingDinoOnnxParams, models: ModelStore) -> None:
        self.params = params
        self.models = models
        self._model: OnnxModel | None = None
        self._tokenizer: Any = None
        self._image_input = "img"
        self._fixed_size: tuple[int, int] | None = None
        self._captions: OrderedDict[tuple[str, ...], CaptionTokens] = OrderedDict()

    def load(self) -> None:
        if self._model is not None:
            return
        self._tokenizer = load_bert_tokenizer(self._tokenizer_path())
        model = load_onnx_model(self.params.model_path, self.params.runtime,
                                key="detector.grounding_dino_onnx.model_path")  # fmt: skip
        require("grounding_dino_onnx", list(model.inputs.values()),
                list(model.outputs.values()), str(model.path))  # fmt: skip
        self._image_input = next(n for n in _IMAGE_INPUTS if n in model.inputs)
        image = model.inputs[self._image_input]
        height, width = image.static_dim(2), image.static_dim(3)
        self._fixed_size = (height, width) if height and width else None
        self._model = model
        if self.params.runtime.warmup_runs:
            blank = np.zeros((480, 640, 3), np.uint8)
            feeds = {self._image_input: self.preprocess_image(blank)}
            feeds.update(self.encode_text(("object",)).feeds())
            model.warm_up(feeds, self.params.runtime.warmup_runs)

    def _tokenizer_path(self) -> Path:
        if self.params.tokenizer:
            return Path(self.params.tokenizer).expanduser()
        return self.models.require(self.params.vocab_model) / "vocab.txt"

    # -- stages: image, text, model, decode (separately timed) --

    def preprocess_image(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 RGB → (1, 3, H', W') float32, resized and ImageNet-normalised."""
        h, w = rgb.shape[:2]
        if self._fixed_size is not None:
            new_h, new_w = self._fixed_size
        else:
            new_h, new_w = resized_size(h, w, self.params.shorter_side, self.params.max_size)
        rgb = pil_resize(rgb, new_w, new_h, "bilinear")
        image = (rgb.astype(np.float32) * np.float32(1 / 255) - IMAGENET_MEAN) / IMAGENET_STD
        return np.ascontiguousarray(image.transpose(2, 0, 1)[None])

    def encode_text(self, prompts: Sequence[str]) -> CaptionTokens:
        """The caption's six text inputs, cached per prompt tuple (a robot repeats itself)."""
        key = tuple(prompts)
        cached = self._captions.get(key)
        if cached is None:
            if self._tokenizer is None:
                self._tokenizer = load_bert_tokenizer(self._tokenizer_path())
            cached = tokenize_caption(self._tokenizer, key, self.params.max_text_len)
            self._captions[key] = cached
            if len(self._captions) > _MAX_CACHED_PROMPTS:
                self._captions.popitem(last=False)
        else:
            self._captions.move_to_end(key)
        return cached

    def forward(self, image: np.ndarray, text: CaptionTokens) -> tuple[np.ndarray, np.ndarray]:
        """→ (logits (Q, L) raw, boxes (Q, 4) normalised cxcywh) of the one image."""
        self.load()
        assert self._model is not None
        feeds = {self._image_input: image, **text.feeds()}
        out = self._model.run(feeds, ["logits", "boxes"])
        return out["logits"][0], out["boxes"][0]

    def decode_phrases(
        self, logits: np.ndarray, boxes: np.ndarray, text: CaptionTokens, width: int, height: int
    ) -> tuple[Detections, GroundedPhrases]:
        """Thresholds and phrase assignment; boxes to pixel xyxy of the original image."""
        found = assign_phrases(logits, text, self.params.box_threshold, self.params.text_threshold)
        cx, cy, bw, bh = (boxes[found.queries, i] for i in range(4))
        xyxy = np.stack([cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2], axis=1)
        xyxy = xyxy.reshape(-1, 4) * np.array([width, height, width, height], np.float32)
        xyxy[:, [0, 2]] = xyxy[:, [0, 2]].clip(0, width)
        xyxy[:, [1, 3]] = xyxy[:, [1, 3]].clip(0, height)
        order = np.argsort(-found.scores, kind="stable")
        labels = tuple(text.prompts[int(found.prompt_ids[i])] for i in order)
        phrases = tuple(found.phrases[i] for i in order)
        ordered = GroundedPhrases(
            found.queries[order], found.prompt_ids[order], found.scores[order], phrases
        )
        return Detections(xyxy[order], found.scores[order], labels), ordered

    def detect(
        self,
        rgb: np.ndarray,
        *,
        prompts: Sequence[str] | None = None,
        timings: RunContext | None = None,
    ) -> Detections:
        """Boxes for ``prompts`` (required: this detector has no fixed vocabulary)."""
        if not prompts:
            raise ValueError("grounding_dino_onnx is open-vocabulary: pass prompts=[...]")
        timings = timings or RunContext()
        self.load()
        with timings.stage("preprocess"):
            image = self.preprocess_image(rgb)
            text = self.encode_text(prompts)
        with timings.stage("model"):
            logits, boxes = self.forward(image, text)
        with timings.stage("decode"):
            detections, _ = self.decode_phrases(logits, boxes, text, rgb.shape[1], rgb.shape[0])
        return detections


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "grounding_dino_onnx",
        GroundingDinoOnnx,
        params=GroundingDinoOnnxParams,
        models=("all_minilm_l6_v2",),
        description="Grounding DINO ONNX export, open vocabulary (your exported weights)",
    )
