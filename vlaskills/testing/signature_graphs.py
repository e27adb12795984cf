"""Small ONNX graphs with the real exports' signatures and outputs computable by hand.

They stand in for weights nobody can download here: the tests check the
backends' pre- and post-processing on them, and ``vlaskills bench`` times the
backends on them (labelled "signature graph": not a real model's speed). Each builder
writes a graph whose input/output names, element types and dynamic axes are
those of the common export (as its export script declares them), and whose
outputs are simple functions of the inputs:

- YOLO (``images`` → ``output0``): a constant table, plus the top-left input
  pixel (red channel) added at ``probe`` (to see the letterbox grey);
- Grounding DINO: ``logits[q, t]`` is ``hi[q]`` where ``input_ids[t]`` is
  query q's first target id, ``mid[q]`` at its second, else -8; query 899
  reads ``position_ids + 0.01 * row sums of text_token_mask`` and query 898
  ``2 * attention_mask + 100 * token_type_ids`` (both minus PROBE_OFFSET); padded to 256 tokens with
  -inf, as the model's ContrastiveEmbed does; ``boxes`` is a constant table;
- SAM encoder: the mean of its input, broadcast to ``[1, 256, 64, 64]``;
- SAM decoder: mask channel k is +4 inside the prompt's rectangle grown by
  ``grow[k]`` pixels (1024 frame) and -4 outside, on the 256x256 low-res grid
  (cell centres at ``4 j + 2``); a box prompt's rectangle is its corners, a
  positive point's a 64-pixel square around it; ``masks`` is upscaled in-graph
  as ``SamOnnxModel.mask_postprocessing`` does; ``iou_predictions`` constant;
- CLIP: the image embedding is the per-channel mean of ``pixel_values``; the
  text embedding counts the ids of three colour words (red, green, blue axes).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

Dim = int | str
OPSET = 17
TYPES = {
    "float32": TensorProto.FLOAT,
    "float16": TensorProto.FLOAT16,
    "int64": TensorProto.INT64,
    "int32": TensorProto.INT32,
    "bool": TensorProto.BOOL,
}


class Graph:
    """A tiny graph-building helper: constants and nodes with generated names."""

    def __init__(self) -> None:
        self.nodes: list[onnx.NodeProto] = []
        self.inits: list[onnx.TensorProto] = []
        self._n = 0

    def const(self, value: Any, dtype: Any = np.float32) -> str:
        self._n += 1
        name = f"c{self._n}"
        self.inits.append(numpy_helper.from_array(np.asarray(value, dtype=dtype), name))
        return name

    def op(self, op_type: str, *inputs: str, out: str | None = None, **attrs: Any) -> str:
        self._n += 1
        name = out or f"t{self._n}"
        self.nodes.append(helper.make_node(op_type, list(inputs), [name], **attrs))
        return name

    def save(
        self,
        path: Path,
        inputs: Sequence[tuple[str, str, Sequence[Dim]]],
        outputs: Sequence[tuple[str, str, Sequence[Dim]]],
        metadata: dict[str, str] | None = None,
    ) -> Path:
        graph = helper.make_graph(
            self.nodes,
            "signature_graph",
            [helper.make_tensor_value_info(n, TYPES[t], list(d)) for n, t, d in inputs],
            [helper.make_tensor_value_info(n, TYPES[t], list(d)) for n, t, d in outputs],
            initializer=self.inits,
        )
        model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
        model.ir_version = 8
        for key, value in (metadata or {}).items():
            entry = model.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.checker.check_model(model)
        onnx.save(model, str(path))
        return path


# -- YOLO (ultralytics) -----------------------------------------------------------------


def yolo_graph(
    path: Path,
    table: np.ndarray,
    *,
    names: Sequence[str] | None = None,
    size: tuple[Dim, Dim] = ("height", "width"),
    probe: tuple[int, int] | None = None,
    dtype: str = "float32",
    metadata: dict[str, str] | None = None,
) -> Path:
    """``images [batch, 3, H, W]`` → ``output0 [batch, *table.shape]`` (constant + probe).

    ``size`` ints make a fixed-size export (ultralytics' default), strings a
    dynamic one (``dynamic=True``, like nudenet's 320n.onnx).
    """
    g = Graph()
    np_type = np.float16 if dtype == "float16" else np.float32
    out = g.const(np.asarray(table, np.float32)[None], np_type)
    if probe is not None:
        a, b = table.shape
        i, j = probe
        zero, one = g.const([0, 0, 0, 0], np.int64), g.const([1, 1, 1, 1], np.int64)
        pixel = g.op("Reshape", g.op("Slice", "images", zero, one), g.const([1, 1, 1], np.int64))
        pads = g.const([0, i, j, 0, a - 1 - i, b - 1 - j], np.int64)
        out = g.op("Add", out, g.op("Pad", pixel, pads))
    g.op("Identity", out, out="output0")
    meta = {"author": "Ultralytics", "stride": "32", "task": "detect", "batch": "1"}
    if names is not None:
        meta["names"] = repr(dict(enumerate(names)))
    if all(isinstance(s, int) for s in size):
        meta["imgsz"] = repr(list(size))
    meta.update(metadata or {})
    return g.save(
        path,
        [("images", dtype, ["batch", 3, *size])],
        [("output0", dtype, ["batch", *table.shape])],
        meta,
    )


# -- Grounding DINO ------------------------------------------------------------------------

QUERIES, MAX_TEXT = 900, 256
PROBE_OFFSET = 20.0  # probe rows are shifted down so that no threshold ever keeps them


def grounding_dino_graph(
    path: Path,
    targets: dict[int, tuple[int, float, int, float]],
    boxes: np.ndarray,
    *,
    image_name: str = "img",
    image_size: tuple[Dim, Dim] = ("height", "width"),
) -> Path:
    """The export of GroundingDINO's export script, with hand-set token logits.

    ``targets[q] = (id1, hi, id2, mid)``; ``boxes`` is (900, 4) normalised cxcywh.
    """
    g = Graph()
    t1, hi, t2, mid = (np.zeros((1, QUERIES, 1), np.float32) for _ in range(4))
    t1[:], t2[:] = -1, -1
    hi[:], mid[:] = -8, -8
    for q, (a, va, b, vb) in targets.items():
        t1[0, q, 0], hi[0, q, 0], t2[0, q, 0], mid[0, q, 0] = a, va, b, vb
    ids = g.op("Unsqueeze", g.op("Cast", "input_ids", to=TensorProto.FLOAT), g.const([1], np.int64))
    second = g.op("Where", g.op("Equal", ids, g.const(t2)), g.const(mid), g.const(-8.0))
    base = g.op("Where", g.op("Equal", ids, g.const(t1)), g.const(hi), second)
    blocks = g.op(
        "ReduceSum",
        g.op("Cast", "text_token_mask", to=TensorProto.FLOAT),
        g.const([2], np.int64),
        keepdims=0,
    )
    probe = g.op(
        "Add",
        g.op("Cast", "position_ids", to=TensorProto.FLOAT),
        g.op("Mul", blocks, g.const(0.01)),
    )
    probe = g.op("Sub", probe, g.const(PROBE_OFFSET))
    mask_f = g.op("Cast", "attention_mask", to=TensorProto.FLOAT)
    type_f = g.op("Cast", "token_type_ids", to=TensorProto.FLOAT)
    masks = g.op("Add", g.op("Mul", mask_f, g.const(2.0)), g.op("Mul", type_f, g.const(100.0)))
    masks = g.op("Sub", masks, g.const(PROBE_OFFSET))
    logits = g.op(
        "Where",
        g.const((np.arange(QUERIES) == 899)[None, :, None], bool),
        g.op("Unsqueeze", probe, g.const([1], np.int64)),
        base,
    )
    logits = g.op(
        "Where",
        g.const((np.arange(QUERIES) == 898)[None, :, None], bool),
        g.op("Unsqueeze", masks, g.const([1], np.int64)),
        logits,
    )
    seq = g.op("Slice", g.op("Shape", "input_ids"), g.const([1], np.int64), g.const([2], np.int64))
    pads = g.op(
        "Concat",
        g.const([0, 0, 0, 0, 0], np.int64),
        g.op("Sub", g.const([MAX_TEXT], np.int64), seq),
        axis=0,
    )
    g.op("Pad", logits, pads, g.const(-np.inf), out="logits")
    batch = g.op("Slice", g.op("Shape", image_name), g.const([0], np.int64), g.const([1], np.int64))
    shape = g.op("Concat", batch, g.const([QUERIES, 4], np.int64), axis=0)
    g.op("Expand", g.const(np.asarray(boxes, np.float32)[None]), shape, out="boxes")
    text = ("batch_size", "seq_len")
    return g.save(
        path,
        [
            (image_name, "float32", ["batch_size", 3, *image_size]),
            ("input_ids", "int64", text),
            ("attention_mask", "bool", text),
            ("position_ids", "int64", text),
            ("token_type_ids", "int64", text),
            ("text_token_mask", "bool", [*text, "seq_len"]),
        ],
        [
            ("logits", "float32", ["batch_size", QUERIES, MAX_TEXT]),
            ("boxes", "float32", ["batch_size", QUERIES, 4]),
        ],
    )


# -- SAM ---------------------------------------------------------------------------------


def sam_encoder_graph(path: Path, *, hwc: bool = False, name: str = "image") -> Path:
    """NCHW ``[1, 3, 1024, 1024]`` (plain image_encoder export) or samexporter's HWC input."""
    g = Graph()
    mean = g.op("ReduceMean", name, keepdims=0)
    g.op("Expand", mean, g.const([1, 256, 64, 64], np.int64), out="image_embeddings")
    dims: list[Dim] = ["image_height", "image_width", 3] if hwc else [1, 3, 1024, 1024]
    return g.save(
        path, [(name, "float32", dims)], [("image_embeddings", "float32", [1, 256, 64, 64])]
    )


def sam_decoder_graph(
    path: Path,
    *,
    grow: Sequence[float] = (48.0, 32.0, 0.0, 16.0),
    iou: Sequence[float] = (0.5, 0.7, 0.9, 0.8),
    batched: bool = False,
) -> Path:
    """The official decoder export (``point_coords`` axis 0 fixed to 1 unless ``batched``)."""
    g = Graph()
    channels = len(grow)
    labels = g.op("Unsqueeze", "point_labels", g.const([2], np.int64))  # (B, P, 1)
    valid = g.op("Greater", labels, g.const(0.5))
    radius = g.op("Where", g.op("Equal", labels, g.const(1.0)), g.const(32.0), g.const(0.0))
    lo = g.op("Where", valid, g.op("Sub", "point_coords", radius), g.const(1e9))
    hi = g.op("Where", valid, g.op("Add", "point_coords", radius), g.const(-1e9))
    tl = g.op("ReduceMin", lo, axes=[1], keepdims=1)  # (B, 1, 2)
    br = g.op("ReduceMax", hi, axes=[1], keepdims=1)
    grow_c = g.const(np.asarray(grow, np.float32).reshape(1, channels, 1, 1))

    def corner(t: str, axis: int) -> str:  # (B, 1, 2) → (B, 1, 1, 1)
        picked = g.op("Gather", t, g.const(axis, np.int64), axis=2)  # (B, 1)
        return g.op("Unsqueeze", picked, g.const([2, 3], np.int64))

    centres = (np.arange(256, dtype=np.float32) + 0.5) * 4
    gx, gy = g.const(centres.reshape(1, 1, 1, 256)), g.const(centres.reshape(1, 1, 256, 1))
    inside_x = g.op(
        "And",
        g.op("GreaterOrEqual", gx, g.op("Sub", corner(tl, 0), grow_c)),
        g.op("Less", gx, g.op("Add", corner(br, 0), grow_c)),
    )
    inside_y = g.op(
        "And",
        g.op("GreaterOrEqual", gy, g.op("Sub", corner(tl, 1), grow_c)),
        g.op("Less", gy, g.op("Add", corner(br, 1), grow_c)),
    )
    g.op("Where", g.op("And", inside_x, inside_y), g.const(4.0), g.const(-4.0), out="low_res_masks")
    lead = g.op(
        "Slice", g.op("Shape", "low_res_masks"), g.const([0], np.int64), g.const([2], np.int64)
    )
    big = g.op(
        "Resize",
        "low_res_masks",
        "",
        "",
        g.op("Concat", lead, g.const([1024, 1024], np.int64), axis=0),
        mode="linear",
        coordinate_transformation_mode="half_pixel",
    )
    scale = g.op("Div", g.const(1024.0), g.op("ReduceMax", "orig_im_size", keepdims=0))
    pre = g.op(
        "Cast",
        g.op("Floor", g.op("Add", g.op("Mul", "orig_im_size", scale), g.const(0.5))),
        to=TensorProto.INT64,
    )
    cropped = g.op("Slice", big, g.const([0, 0], np.int64), pre, g.const([2, 3], np.int64))
    orig = g.op("Cast", "orig_im_size", to=TensorProto.INT64)
    g.op(
        "Resize",
        cropped,
        "",
        "",
        g.op("Concat", lead, orig, axis=0),
        mode="linear",
        coordinate_transformation_mode="half_pixel",
        out="masks",
    )
    shape = g.op(
        "Concat",
        g.op(
            "Slice", g.op("Shape", "point_coords"), g.const([0], np.int64), g.const([1], np.int64)
        ),
        g.const([channels], np.int64),
        axis=0,
    )
    g.op("Expand", g.const(np.asarray(iou, np.float32)[None]), shape, out="iou_predictions")
    batch: Dim = "num_prompts" if batched else 1
    return g.save(
        path,
        [
            ("image_embeddings", "float32", [1, 256, 64, 64]),
            ("point_coords", "float32", [batch, "num_points", 2]),
            ("point_labels", "float32", [batch, "num_points"]),
            ("mask_input", "float32", [1, 1, 256, 256]),
            ("has_mask_input", "float32", [1]),
            ("orig_im_size", "float32", [2]),
        ],
        [
            ("masks", "float32", [batch, channels, "height", "width"]),
            ("iou_predictions", "float32", [batch, channels]),
            ("low_res_masks", "float32", [batch, channels, 256, 256]),
        ],
    )


# -- CLIP --------------------------------------------------------------------------------


def clip_vision_graph(path: Path, *, hf: bool = True) -> Path:
    """HF ``vision_model.onnx`` (pixel_values → image_embeds, last_hidden_state) or
    an OpenAI-style ``visual.onnx`` (input [1, 3, 224, 224] → output)."""
    g = Graph()
    name = "pixel_values" if hf else "input"
    embeds = g.op(
        "ReduceMean", name, axes=[2, 3], keepdims=0, out="image_embeds" if hf else "output"
    )
    if hf:
        g.op("Unsqueeze", embeds, g.const([1], np.int64), out="last_hidden_state")
        return g.save(
            path,
            [(name, "float32", ["batch_size", "num_channels", "height", "width"])],
            [
                ("image_embeds", "float32", ["batch_size", 3]),
                ("last_hidden_state", "float32", ["batch_size", 1, 3]),
            ],
        )
    return g.save(path, [(name, "float32", [1, 3, 224, 224])], [("output", "float32", [1, 3])])


def clip_text_graph(
    path: Path, word_ids: Sequence[int], *, hf: bool = True, attention_mask: bool = False
) -> Path:
    """HF ``text_model.onnx`` (input_ids [+ attention_mask] → text_embeds) or an
    OpenAI-style ``textual.onnx`` (int32 input [1, 77] → output): counts of ``word_ids``."""
    g = Graph()
    name = "input_ids" if hf else "input"
    ids = g.op("Unsqueeze", g.op("Cast", name, to=TensorProto.INT64), g.const([2], np.int64))
    hits = g.op(
        "Cast",
        g.op("Equal", ids, g.const(np.asarray(word_ids, np.int64).reshape(1, 1, -1), np.int64)),
        to=TensorProto.FLOAT,
    )
    if attention_mask:
        weight = g.op(
            "Unsqueeze",
            g.op("Cast", "attention_mask", to=TensorProto.FLOAT),
            g.const([2], np.int64),
        )
        hits = g.op("Mul", hits, weight)
    out = "text_embeds" if hf else "output"
    embeds = g.op(
        "Add", g.op("ReduceSum", hits, g.const([1], np.int64), keepdims=0), g.const(1e-3), out=out
    )
    if not hf:
        return g.save(path, [(name, "int32", [1, 77])], [(out, "float32", [1, 3])])
    g.op("Unsqueeze", embeds, g.const([1], np.int64), out="last_hidden_state")
    text = ["batch_size", "sequence_length"]
    inputs = [(name, "int64", text)] + (
        [("attention_mask", "int64", text)] if attention_mask else []
    )
    return g.save(
        path,
        inputs,
        [
            (out, "float32", ["batch_size", 3]),
            ("last_hidden_state", "float32", ["batch_size", 1, 3]),
        ],
    )
