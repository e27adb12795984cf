"""Latency of the ONNX backends on their signature graphs, for ``vlaskills bench``.

Without real Grounding DINO, SAM or CLIP weights, each backend runs on the
signature-faithful graph of :mod:`vlaskills.testing.signature_graphs` against a real 640x480
frame. The pre- and post-processing stages (resizes, tokenising, decoding,
mask upscaling) are the real code on real-sized data, so their times are
meaningful; the ``model`` stage is a toy graph's and says nothing about a real
model's speed. Every figure is therefore labelled "signature graph".
"""

from __future__ import annotations

import tempfile
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..models import ModelStore
from ..perception_plugins.clip_onnx import ClipOnnx, ClipOnnxParams
from ..perception_plugins.clip_tokenizer import ClipTokenizer
from ..perception_plugins.grounding_dino_onnx import GroundingDinoOnnx, GroundingDinoOnnxParams
from ..perception_plugins.onnx_session import RuntimeParams
from ..perception_plugins.sam_onnx import SamOnnx, SamOnnxParams
from ..perception_plugins.yolo_onnx import YoloOnnx, YoloOnnxParams
from ..testing import signature_graphs as graphs
from ..types import Frame
from .measure import measure

__all__ = ["LABEL", "signature_graph_latency"]

LABEL = "signature graph"
_measure = partial(measure, warmup=1)  # one warm-up run: the graphs are small
_BOXES = np.array([[40, 60, 260, 300], [300, 100, 560, 420], [100, 250, 330, 470]], np.float32)


def _yolo(folder: Path, frame: Frame, runtime: RuntimeParams, repeat: int) -> dict[str, Any]:
    rng = np.random.default_rng(0)
    table = rng.random((84, 8400), dtype=np.float32) * 0.2  # yolov8n at 640: 80 classes
    table[:4] *= 3200
    path = graphs.yolo_graph(folder / "yolo.onnx", table, names=[f"c{i}" for i in range(80)],
                             size=(640, 640))  # fmt: skip
    det = YoloOnnx(YoloOnnxParams(model_path=str(path), runtime=runtime), ModelStore(folder))
    det.load()
    tensor = det.preprocess(frame.rgb)
    out = det.forward(tensor)
    return {
        "providers": det._model.providers if det._model else [],
        "preprocess": _measure(lambda: det.preprocess(frame.rgb), repeat),
        "model": _measure(lambda: det.forward(tensor), repeat),
        "decode": _measure(lambda: det.decode(out, frame.width, frame.height), repeat),
        "detect": _measure(lambda: det.detect(frame.rgb), repeat),
    }


def _gdino(folder: Path, frame: Frame, runtime: RuntimeParams, store: ModelStore,
           repeat: int) -> dict[str, Any]:  # fmt: skip
    rng = np.random.default_rng(1)
    boxes = np.column_stack([rng.random((900, 2)), rng.random((900, 2)) * 0.3]).astype(np.float32)
    targets = {q: (4937, 2.0, 3899, 0.0) for q in range(0, 900, 30)}  # "cat", "dog"
    path = graphs.grounding_dino_graph(folder / "gdino.onnx", targets, boxes)
    det = GroundingDinoOnnx(GroundingDinoOnnxParams(model_path=str(path), runtime=runtime), store)
    det.load()
    prompts = ["cat", "dog", "red mug"]
    image, text = det.preprocess_image(frame.rgb), det.encode_text(prompts)
    logits, qboxes = det.forward(image, text)
    from ..perception_plugins.grounding_text import tokenize_caption

    return {
        "providers": det._model.providers if det._model else [],
        "preprocess_image": _measure(lambda: det.preprocess_image(frame.rgb), repeat),
        "tokenize_uncached": _measure(lambda: tokenize_caption(det._tokenizer, prompts), repeat),
        "model": _measure(lambda: det.forward(image, text), repeat),
        "decode": _measure(
            lambda: det.decode_phrases(logits, qboxes, text, frame.width, frame.height), repeat
        ),
        "detect": _measure(lambda: det.detect(frame.rgb, prompts=prompts), repeat),
    }


def _sam(folder: Path, frame: Frame, runtime: RuntimeParams, repeat: int) -> dict[str, Any]:
    encoder = graphs.sam_encoder_graph(folder / "sam_encoder.onnx")
    decoder = graphs.sam_decoder_graph(folder / "sam_decoder.onnx")
    params = SamOnnxParams(encoder_path=str(encoder), decoder_path=str(decoder), runtime=runtime)
    sam = SamOnnx(params)
    sam.load()
    sam.segment(frame, _BOXES)
    return {
        "providers": sam._decoder.providers if sam._decoder else [],
        "preprocess": _measure(lambda: sam.preprocess(frame.rgb), repeat),
        "embedding_cached": _measure(lambda: sam.embedding(frame), repeat),
        "segment_3_boxes_cached_embedding": _measure(lambda: sam.segment(frame, _BOXES), repeat),
        "segment_3_boxes_new_frame": _measure(
            lambda: sam.segment(Frame(rgb=frame.rgb.copy()), _BOXES), max(3, repeat // 4)
        ),
    }


def _clip(folder: Path, frame: Frame, runtime: RuntimeParams, store: ModelStore,
          repeat: int) -> dict[str, Any]:  # fmt: skip
    tokenizer = ClipTokenizer(store.require("clip_bpe_vocab") / "bpe_simple_vocab_16e6.txt.gz")
    words = [tokenizer.encode(w)[0] for w in ("red", "green", "blue")]
    vision = graphs.clip_vision_graph(folder / "clip_vision.onnx")
    text = graphs.clip_text_graph(folder / "clip_text.onnx", words)
    params = ClipOnnxParams(vision_path=str(vision), text_path=str(text), runtime=runtime)
    clip = ClipOnnx(params, store)
    clip.load()
    prompts = ["a red object", "a green object", "a blue object"]
    return {
        "providers": clip._vision.providers if clip._vision else [],
        "score_1_box": _measure(lambda: clip.score(frame, _BOXES[0], None, prompts), repeat),
        "score_3_boxes_batched": _measure(
            lambda: clip.score_many(frame, _BOXES, None, prompts), repeat
        ),
    }


def signature_graph_latency(
    repeat: int = 20,
    frame: Frame | None = None,
    models: ModelStore | None = None,
    runtime: RuntimeParams | None = None,
) -> dict[str, Any]:
    """Per-backend stage latency (median, p95 ms) on signature graphs, labelled as such.

    ``frame`` defaults to the bench's 640x480 Middlebury frame; ``models`` is
    the model store (for the BERT and CLIP vocabularies); ``runtime`` the
    execution providers (default: CUDA if present, else CPU).
    """
    if frame is None:
        from ..samples import sample_frame

        frame = sample_frame()[0]
    store = models or ModelStore()
    runtime = runtime or RuntimeParams(warmup_runs=1)
    with tempfile.TemporaryDirectory(prefix="vlaskills-signature-") as tmp:
        folder = Path(tmp)
        backends = {
            "yolo_onnx": _yolo(folder, frame, runtime, repeat),
            "grounding_dino_onnx": _gdino(folder, frame, runtime, store, repeat),
            "sam_onnx": _sam(folder, frame, runtime, repeat),
            "clip_onnx": _clip(folder, frame, runtime, store, repeat),
        }
    return {
        "label": LABEL,
        "note": "weights are synthetic graphs with the real exports' signatures: pre/post-"
        "processing times are real, 'model' times are not a real model's speed",
        "frame": f"{frame.width}x{frame.height}",
        "backends": backends,
    }
