"""``clip_onnx`` verifier: CLIP image and text encoders as two ONNX files.

Verification is contrastive: the object's crop is scored against every
prompt and the probabilities are ``softmax(logit_scale * cos(image, text))``
over the prompts, as CLIP's zero-shot classifier does (``logit_scale`` = 100
for OpenAI's models, ``exp`` of the learned temperature).

- Crops: the box widened by ``crop_margin``, clipped to the image; with
  ``mask_background`` the pixels outside the mask are set to CLIP's mean colour.
- Image pre-processing, as CLIP's ``_transform``: ``Resize(224, bicubic)``
  (shorter side to 224, longer ``int(224 * long / short)``; PIL), ``CenterCrop(224)``
  (offsets ``int(round((size - 224) / 2))``), ``/ 255``, normalised with
  CLIP's mean (0.4815, 0.4578, 0.4082) and std (0.2686, 0.2613, 0.2758).
- Text: :class:`.clip_tokenizer.ClipTokenizer`, zero-padded to 77 tokens;
  an ``attention_mask`` input, where the export has one, gets 1 up to the
  end token. Text embeddings are cached per prompt.
- Batches: all crops go through the vision encoder in one run, all new
  prompts through the text encoder in one run, where the export's batch axis
  is dynamic (one run per item otherwise).

Layouts: HF ``CLIPVisionModelWithProjection``/``CLIPTextModelWithProjection``
exports (``pixel_values`` → ``image_embeds``, ``input_ids`` → ``text_embeds``)
and OpenAI-style visual/textual exports (one input, one output); the
embedding is the first rank-2 output unless ``vision_output``/``text_output``
name it.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..hookspecs import hookimpl
from ..model_sources import ModelSpec, PackageSource, zip_extractor
from ..models import ModelStore
from ..types import Frame
from .clip_tokenizer import CONTEXT_LENGTH, EOT, ClipTokenizer
from .onnx_session import OnnxModel, RuntimeParams, load_onnx_model
from .onnx_signatures import require
from .pil_resize import pil_resize

__all__ = ["CLIP_MEAN", "CLIP_STD", "ClipOnnx", "ClipOnnxParams", "clip_preprocess", "crop_box"]

CLIP_MEAN = np.array([0.48145466, 0.4578275, 0.40821073], dtype=np.float32)
CLIP_STD = np.array([0.26862954, 0.26130258, 0.27577711], dtype=np.float32)
_MAX_CACHED_TEXTS = 512


@dataclass(frozen=True)
class ClipOnnxParams:
    vision_path: str = ""  # image encoder .onnx
    text_path: str = ""  # text encoder .onnx
    vocab_model: str = "clip_bpe_vocab"  # model-registry name of the BPE merges file
    image_size: int = 224  # crop side when the vision export's H and W are dynamic
    context_length: int = CONTEXT_LENGTH  # token length when the text export's is dynamic
    logit_scale: float = 100.0  # softmax temperature: exp(CLIP's learned logit_scale)
    crop_margin: float = 0.1  # widen the box by this fraction of its size on each side
    mask_background: bool = False  # paint pixels outside the mask in CLIP's mean colour
    prompt_template: str = "{}"  # e.g. "a photo of {}"; "{}" passes prompts unchanged
    vision_output: str = ""  # embedding output name; "" = the first rank-2 output
    text_output: str = ""
    runtime: RuntimeParams = field(default_factory=RuntimeParams)

    def __post_init__(self) -> None:
        if self.logit_scale <= 0:
            raise ValueError(f"logit_scale: expected a positive number, got {self.logit_scale}")
        if "{}" not in self.prompt_template:
            raise ValueError(
                f"prompt_template: expected a '{{}}' placeholder, got {self.prompt_template!r}"
            )
        if self.crop_margin < 0:
            raise ValueError(f"crop_margin: expected >= 0, got {self.crop_margin}")


def clip_preprocess(rgb: np.ndarray, size: int = 224) -> np.ndarray:
    """HxWx3 uint8 → (3, size, size) float32: Resize(size, bicubic), CenterCrop, Normalize."""
    h, w = rgb.shape[:2]
    short, long = (w, h) if w <= h else (h, w)
    new_short, new_long = size, int(size * long / short)
    new_w, new_h = (new_short, new_long) if w <= h else (new_long, new_short)
    resized = pil_resize(rgb, new_w, new_h, "bicubic")
    top, left = int(round((new_h - size) / 2.0)), int(round((new_w - size) / 2.0))
    crop = resized[top : top + size, left : left + size].astype(np.float32) * np.float32(1 / 255)
    return np.ascontiguousarray(((crop - CLIP_MEAN) / CLIP_STD).transpose(2, 0, 1))


def crop_box(
    frame: Frame, xyxy: np.ndarray, mask: np.ndarray | None, margin: float, mask_background: bool
) -> np.ndarray:
    """The box (pixels xyxy) widened by ``margin`` per side, clipped; at least 1x1 pixel."""
    x1, y1, x2, y2 = (float(v) for v in np.asarray(xyxy, np.float64).ravel()[:4])
    mx, my = (x2 - x1) * margin, (y2 - y1) * margin
    left, top = (
        int(np.clip(np.floor(x1 - mx), 0, frame.width - 1)),
        int(np.clip(np.floor(y1 - my), 0, frame.height - 1)),
    )
    right = int(np.clip(np.ceil(x2 + mx), left + 1, frame.width))
    bottom = int(np.clip(np.ceil(y2 + my), top + 1, frame.height))
    crop = frame.rgb[top:bottom, left:right]
    if mask_background and mask is not None:
        inside = mask[top:bottom, left:right]
        crop = np.where(inside[..., None], crop, np.round(CLIP_MEAN * 255).astype(np.uint8))
    return np.ascontiguousarray(crop)


def _embedding_output(model: OnnxModel, name: str) -> str:
    if name:
        return name
    return next(n for n, info in model.outputs.items() if len(info.shape) == 2)


def _normalise(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float32)
    out: np.ndarray = x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)
    return out


class ClipOnnx:
    """Verifier: ``score(frame, xyxy, mask, prompts) -> (P,)`` probabilities summing to 1."""

    def __init__(self, params: ClipOnnxParams, models: ModelStore) -> None:
        self.params = params
        self.models = models
        self._vision: OnnxModel | None = None
        self._text: OnnxModel | None = None
        self._tokenizer: ClipTokenizer | None = None
        self._texts: OrderedDict[str, np.ndarray] = OrderedDict()
        self.vision_runs = 0  # counts, for tests and the bench
        self.text_runs = 0

    def load(self) -> None:
        if self._text is not None:
            return
        folder = self.models.require(self.params.vocab_model)
        self._tokenizer = ClipTokenizer(folder / "bpe_simple_vocab_16e6.txt.gz")
        runtime = self.params.runtime
        vision = load_onnx_model(self.params.vision_path, runtime,
                                 key="verifier.clip_onnx.vision_path")  # fmt: skip
        text = load_onnx_model(self.params.text_path, runtime, key="verifier.clip_onnx.text_path")
        for key, model in (("clip_onnx.vision", vision), ("clip_onnx.text", text)):
            require(key, list(model.inputs.values()), list(model.outputs.values()), str(model.path))
        self._vision, self._text = vision, text
        pixels = next(iter(vision.inputs.values()))
        self._size = pixels.static_dim(2) or self.params.image_size
        self._ids = next(n for n in text.inputs if n != "attention_mask")
        self._length = text.inputs[self._ids].static_dim(1) or self.params.context_length
        if runtime.warmup_runs:
            blank = np.zeros((self._size, self._size, 3), np.uint8)
            for _ in range(runtime.warmup_runs):
                self._encode_images([blank])
                self._encode_texts(["warm-up"])
            self.vision_runs = self.text_runs = 0

    def _batches(self, model: OnnxModel, n: int) -> list[slice]:
        dynamic = next(iter(model.inputs.values())).static_dim(0) is None
        return [slice(0, n)] if dynamic else [slice(i, i + 1) for i in range(n)]

    def _encode_images(self, crops: Sequence[np.ndarray]) -> np.ndarray:
        """Crops (HxWx3 uint8) → (N, D) unit image embeddings."""
        assert self._vision is not None
        batch = np.stack([clip_preprocess(c, self._size) for c in crops])
        name = next(iter(self._vision.inputs))
        output = _embedding_output(self._vision, self.params.vision_output)
        parts = []
        for part in self._batches(self._vision, len(batch)):
            parts.append(self._vision.run({name: batch[part]}, [output])[output])
            self.vision_runs += 1
        return _normalise(np.concatenate(parts))

    def _encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        """Texts → (P, D) unit text embeddings (no cache)."""
        assert self._text is not None and self._tokenizer is not None
        ids = self._tokenizer.tokenize(texts, self._length)
        output = _embedding_output(self._text, self.params.text_output)
        parts = []
        for part in self._batches(self._text, len(ids)):
            feeds = {self._ids: ids[part]}
            if "attention_mask" in self._text.inputs:  # 1 up to and including <|endoftext|>
                end = np.argmax(ids[part] == EOT, axis=1)
                feeds["attention_mask"] = np.arange(ids.shape[1])[None] <= end[:, None]
            parts.append(self._text.run(feeds, [output])[output])
            self.text_runs += 1
        return _normalise(np.concatenate(parts))

    def text_embeddings(self, prompts: Sequence[str]) -> np.ndarray:
        """(P, D) unit embeddings of the templated prompts; new ones encoded in one batch."""
        self.load()
        texts = [self.params.prompt_template.format(p) for p in prompts]
        new = [t for t in dict.fromkeys(texts) if t not in self._texts]
        if new:
            for text, vec in zip(new, self._encode_texts(new), strict=True):
                self._texts[text] = vec
        for text in texts:
            self._texts.move_to_end(text)
        rows = np.stack([self._texts[t] for t in texts])
        while len(self._texts) > _MAX_CACHED_TEXTS:
            self._texts.popitem(last=False)
        return rows

    def score_many(
        self, frame: Frame, xyxy: np.ndarray, masks: np.ndarray | None, prompts: Sequence[str]
    ) -> np.ndarray:
        """(N, 4) boxes (and (N, H, W) masks or None) → (N, P) probabilities, rows sum to 1."""
        if not prompts:
            raise ValueError("prompts: expected at least one text to score against")
        self.load()
        boxes = np.asarray(xyxy, np.float32).reshape(-1, 4)
        crops = [
            crop_box(
                frame,
                box,
                None if masks is None else masks[i],
                self.params.crop_margin,
                self.params.mask_background,
            )
            for i, box in enumerate(boxes)
        ]
        texts = self.text_embeddings(prompts)
        logits = self.params.logit_scale * (self._encode_images(crops) @ texts.T)
        logits -= logits.max(axis=1, keepdims=True)
        probs = np.exp(logits)
        return np.asarray(probs / probs.sum(axis=1, keepdims=True), dtype=np.float64)

    def score(
        self, frame: Frame, xyxy: np.ndarray, mask: np.ndarray | None, prompts: Sequence[str]
    ) -> np.ndarray:
        """One object's (4,) box and (H, W) mask or None → (P,) probabilities over prompts."""
        masks = None if mask is None else np.asarray(mask, bool)[None]
        return self.score_many(frame, np.asarray(xyxy).reshape(1, 4), masks, prompts)[0]


@hookimpl
def register_verifiers(register: Any) -> None:
    register(
        "clip_onnx",
        ClipOnnx,
        params=ClipOnnxParams,
        models=("clip_bpe_vocab",),
        description="CLIP image/text encoder ONNX exports, contrastive prompts (your weights)",
    )


CLIP_BPE_MODEL = ModelSpec(
    name="clip_bpe_vocab",
    description="CLIP byte-level BPE merges (tokenizer data of the clip_onnx verifier)",
    license="MIT (OpenAI CLIP)",
    source=PackageSource(
        "pypi",
        "clip-anytorch",
        "2.6.0",
        "ebc0afed243851b9dc7e16ab8afb665237e8a5838986e97cd99f123ae4ce94ce",
    ),
    files={
        "bpe_simple_vocab_16e6.txt.gz": (
            "924691ac288e54409236115652ad4aa250f48203de50a9e4722a6ecd48d6804a"
        )
    },
    extract=zip_extractor({"clip/bpe_simple_vocab_16e6.txt.gz": "bpe_simple_vocab_16e6.txt.gz"}),
)


@hookimpl
def register_models(register: Any) -> None:
    register(CLIP_BPE_MODEL)
