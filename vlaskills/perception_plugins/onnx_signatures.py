"""The ONNX signatures each backend expects, and an exact comparison against a file's.

A signature lists the inputs the backend feeds and the outputs it reads:
names (or position, for exports whose names vary), element types, rank and
each axis' size. An axis is one of

- an ``int``: that size; a dynamic axis in the file is accepted too;
- a ``str``: the export's name for an axis that *must* be dynamic, because
  the backend feeds varying sizes (the number of text tokens, of points);
- ``None``: any size.

Backends check their sessions on load (:func:`require`), and
``vlaskills models check`` (:mod:`vlaskills.model_check`) checks a file
before it is configured; both say exactly what differs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..failures import BackendError
from ..hints import Hint
from .onnx_session import TensorInfo

__all__ = ["SIGNATURES", "Difference", "Signature", "TensorSpec", "compare", "require"]

F32 = ("float32", "float16")  # FP16 exports are accepted: inputs are cast on the way in
INT = ("int64", "int32")
MASK = ("bool", "int64", "int32")  # some exports trace masks as integers
_TYPE_NAMES = {
    "tensor(float)": "float32", "tensor(float16)": "float16", "tensor(double)": "float64",
    "tensor(int64)": "int64", "tensor(int32)": "int32", "tensor(bool)": "bool",
    "tensor(uint8)": "uint8", "tensor(int8)": "int8",
}  # fmt: skip


@dataclass(frozen=True)
class TensorSpec:
    """One tensor the backend feeds or reads. ``names`` = () matches by position."""

    names: tuple[str, ...]
    dtypes: tuple[str, ...]
    dims: tuple[int | str | None, ...]
    what: str  # what the backend puts there / reads from it
    optional: bool = False

    def label(self, index: int, kind: str) -> str:
        return f"{kind} '{self.names[0]}'" if self.names else f"{kind} #{index}"


@dataclass(frozen=True)
class Signature:
    key: str  # "<backend>" or "<backend>.<part>" for multi-file backends
    backend: str
    role: str
    description: str
    inputs: tuple[TensorSpec, ...]
    outputs: tuple[TensorSpec, ...]
    export_hint: str  # how to produce a file that matches


@dataclass(frozen=True)
class Difference:
    where: str
    expected: str
    found: str

    def __str__(self) -> str:
        return f"{self.where}: expected {self.expected}, found {self.found}"


def dtype_name(info: TensorInfo) -> str:
    return _TYPE_NAMES.get(info.type, info.type)


def _describe_dim(dim: int | str | None) -> str:
    if isinstance(dim, int) and dim > 0:
        return str(dim)
    return f"dynamic ({dim})" if isinstance(dim, str) and dim else "dynamic"


def _check_tensor(spec: TensorSpec, info: TensorInfo, where: str) -> list[Difference]:
    diffs = []
    dtype = dtype_name(info)
    if dtype not in spec.dtypes:
        diffs.append(Difference(where, f"dtype {' or '.join(spec.dtypes)}", f"dtype {dtype}"))
    if len(info.shape) != len(spec.dims):
        shape = "[" + ", ".join(_describe_dim(d) for d in info.shape) + "]"
        diffs.append(Difference(where, f"rank {len(spec.dims)}", f"rank {len(info.shape)} {shape}"))
        return diffs
    for axis, (want, have) in enumerate(zip(spec.dims, info.shape, strict=True)):
        fixed = have if isinstance(have, int) and have > 0 else None
        if isinstance(want, int) and fixed is not None and fixed != want:
            diffs.append(Difference(f"{where} axis {axis}", f"size {want}", f"size {fixed}"))
        elif isinstance(want, str) and fixed is not None:
            diffs.append(Difference(
                f"{where} axis {axis}",
                f"a dynamic axis ('{want}': the backend feeds varying sizes)",
                f"fixed size {fixed}; re-export with this axis in dynamic_axes",
            ))  # fmt: skip
    return diffs


def _match(
    specs: Sequence[TensorSpec], tensors: Sequence[TensorInfo], kind: str, strict: bool
) -> list[Difference]:
    diffs: list[Difference] = []
    by_name = {t.name: t for t in tensors}
    used: set[str] = set()
    positional = [t for t in tensors if all(t.name not in s.names for s in specs)]
    next_positional = 0
    for index, spec in enumerate(specs):
        where = spec.label(index, kind)
        if spec.names:
            found = next((by_name[n] for n in spec.names if n in by_name), None)
            if found is None:
                if not spec.optional:
                    names = " or ".join(f"'{n}'" for n in spec.names)
                    have = ", ".join(f"'{t.name}'" for t in tensors) or "none"
                    diffs.append(Difference(where, f"an {kind} named {names} ({spec.what})",
                                            f"{kind}s {have}"))  # fmt: skip
                continue
        else:
            if next_positional >= len(positional):
                if not spec.optional:
                    diffs.append(Difference(where, f"an {kind} ({spec.what})", "none left"))
                continue
            found = positional[next_positional]
            next_positional += 1
            where = f"{kind} '{found.name}' (#{index}, {spec.what})"
        used.add(found.name)
        diffs += _check_tensor(spec, found, where)
    if strict:
        for extra in (t for t in tensors if t.name not in used):
            diffs.append(Difference(f"{kind} '{extra.name}'", f"no such {kind} (the backend "
                                    "feeds only the inputs listed)", "an extra input"))  # fmt: skip
    return diffs


def compare(
    signature: Signature, inputs: Sequence[TensorInfo], outputs: Sequence[TensorInfo]
) -> list[Difference]:
    """Every difference between ``signature`` and a file's declared inputs and outputs."""
    return _match(signature.inputs, inputs, "input", strict=True) + _match(
        signature.outputs, outputs, "output", strict=False
    )


def require(
    key: str, inputs: Sequence[TensorInfo], outputs: Sequence[TensorInfo], path: str
) -> None:
    """Raise BackendError listing every difference when a loaded file does not match ``key``."""
    signature = SIGNATURES[key]
    diffs = compare(signature, inputs, outputs)
    if diffs:
        listing = "; ".join(str(d) for d in diffs)
        raise BackendError(
            f"{path} does not have the {signature.description} signature: {listing}",
            hints=[
                signature.export_hint,
                Hint.fix_setup(
                    f"vlaskills models check {path} --role {key}", "check the model file"
                ),
            ],
        )


def _t(
    names: str | tuple[str, ...],
    dtypes: tuple[str, ...],
    dims: tuple[int | str | None, ...],
    what: str,
    optional: bool = False,
) -> TensorSpec:
    return TensorSpec((names,) if isinstance(names, str) else names, dtypes, dims, what, optional)


_YOLO = Signature(
    "yolo_onnx", "yolo_onnx", "detector", "ultralytics YOLO detection export",
    inputs=(_t((), F32, (None, 3, None, None), "letterboxed RGB in [0, 1], NCHW"),),
    outputs=(_t((), F32, (None, None, None), "v5 [1,N,5+C], v8 [1,4+C,N], end2end [1,K,6]"),),
    export_hint="export with ultralytics: yolo export model=yolov8n.pt format=onnx",
)  # fmt: skip
_GDINO = Signature(
    "grounding_dino_onnx", "grounding_dino_onnx", "detector", "Grounding DINO export",
    inputs=(
        _t(("img", "image", "samples"), F32, (None, 3, None, None), "ImageNet-normalised RGB"),
        _t("input_ids", INT, (None, "seq_len"), "BERT WordPiece ids of the caption"),
        _t("attention_mask", MASK, (None, "seq_len"), "1 for every caption token"),
        _t("position_ids", INT, (None, "seq_len"), "positions restarting in each phrase"),
        _t("token_type_ids", INT, (None, "seq_len"), "zeros"),
        _t("text_token_mask", MASK, (None, "seq_len", "seq_len"), "block-diagonal phrase mask"),
    ),
    outputs=(
        _t("logits", F32, (None, None, None), "[1, queries, max_text_len] token logits"),
        _t("boxes", F32, (None, None, 4), "[1, queries, 4] normalised cx, cy, w, h"),
    ),
    export_hint="export with the GroundingDINO repository's ONNX export script (inputs img, "
    "input_ids, attention_mask, position_ids, token_type_ids, text_token_mask; outputs logits, "
    "boxes; dynamic seq_len)",
)  # fmt: skip
_SAM_ENCODER = Signature(
    "sam_onnx.encoder", "sam_onnx", "segmenter", "SAM image encoder (NCHW 1024x1024)",
    inputs=(_t((), F32, (1, 3, 1024, 1024), "resized, normalised, zero-padded RGB"),),
    outputs=(_t((), F32, (1, 256, 64, 64), "image embedding"),),
    export_hint="export the image encoder with a [1,3,1024,1024] float input, or the "
    "samexporter encoder ([H,W,3] input)",
)  # fmt: skip
_SAM_ENCODER_HWC = Signature(
    "sam_onnx.encoder_hwc", "sam_onnx", "segmenter", "SAM image encoder (HWC, resized only)",
    inputs=(_t((), F32, (None, None, 3), "RGB resized to longest side 1024, 0-255"),),
    outputs=(_t((), F32, (1, 256, 64, 64), "image embedding"),),
    export_hint="export the encoder with samexporter (input_image [H,W,3])",
)  # fmt: skip
_SAM_DECODER = Signature(
    "sam_onnx.decoder", "sam_onnx", "segmenter", "SAM prompt decoder (official export)",
    inputs=(
        _t("image_embeddings", F32, (None, 256, 64, 64), "the frame's embedding"),
        _t("point_coords", F32, (None, "num_points", 2), "points in the 1024 input frame"),
        _t("point_labels", F32, (None, "num_points"), "1 fg, 0 bg, 2/3 box corners, -1 pad"),
        _t("mask_input", F32, (None, 1, 256, 256), "zeros (no previous mask)"),
        _t("has_mask_input", F32, (1,), "0"),
        _t("orig_im_size", F32, (2,), "original height, width"),
    ),
    outputs=(
        _t("masks", F32, (None, None, None, None), "mask logits at the original size"),
        _t("iou_predictions", F32, (None, None), "predicted IoU per mask"),
        _t("low_res_masks", F32, (None, None, 256, 256), "256x256 mask logits"),
    ),
    export_hint="export with segment-anything's scripts/export_onnx_model.py "
    "(MobileSAM's and EfficientSAM's exports of the same decoder work too)",
)  # fmt: skip
_CLIP_VISION = Signature(
    "clip_onnx.vision", "clip_onnx", "verifier", "CLIP image encoder",
    inputs=(_t((), F32, (None, 3, None, None), "CLIP-normalised 224x224 crops"),),
    outputs=(_t((), F32, (None, None), "image embedding (projected)"),),
    export_hint="export CLIPVisionModelWithProjection (vision_model.onnx: pixel_values → "
    "image_embeds) or OpenAI CLIP's visual encoder",
)  # fmt: skip
_CLIP_TEXT = Signature(
    "clip_onnx.text", "clip_onnx", "verifier", "CLIP text encoder",
    inputs=(
        _t((), INT, (None, None), "CLIP BPE ids, <|startoftext|> … <|endoftext|>, zero-padded"),
        _t("attention_mask", INT, (None, None), "1 for real tokens", optional=True),
    ),
    outputs=(_t((), F32, (None, None), "text embedding (projected)"),),
    export_hint="export CLIPTextModelWithProjection (text_model.onnx: input_ids → text_embeds) "
    "or OpenAI CLIP's text encoder",
)  # fmt: skip
_SSD = Signature(
    "mobilenet_ssd", "mobilenet_ssd", "detector", "MediaPipe SSD MobileNetV2 (converted)",
    inputs=(_t((), F32, (1, 3, 300, 300), "RGB in [-1, 1]"),),
    outputs=(
        _t((), F32, (1, None, 4), "raw box encodings"),
        _t((), F32, (1, None, None), "class logits"),
    ),
    export_hint="vlaskills models pull ssd_mobilenetv2_oidv4",
)  # fmt: skip
_U2NETP = Signature(
    "u2netp", "u2netp", "segmenter", "U^2-Net-p salient-object export",
    inputs=(_t((), F32, (1, 3, 320, 320), "ImageNet-normalised RGB"),),
    outputs=(_t((), F32, (None, 1, None, None), "saliency map"),),
    export_hint="vlaskills models pull u2netp",
)  # fmt: skip

SIGNATURES: dict[str, Signature] = {
    s.key: s
    for s in (
        _YOLO,
        _GDINO,
        _SAM_ENCODER,
        _SAM_ENCODER_HWC,
        _SAM_DECODER,
        _CLIP_VISION,
        _CLIP_TEXT,
        _SSD,
        _U2NETP,
    )
}
