"""``yolo_onnx`` detector: ultralytics YOLO ONNX exports (v5, v8/v11, end-to-end).

Pre-processing is ultralytics' ``LetterBox``: resize keeping the aspect ratio
(``r = min(H_in / h, W_in / w)``, ``new = round(w * r), round(h * r)``, bilinear),
pad with grey 114 split evenly between the sides (``round(d / 2 ∓ 0.1)``),
RGB, CHW, ``/ 255``. For exports with dynamic height/width, ``rect`` pads
only up to a multiple of the stride, as ultralytics' ``auto`` letterbox does.

The output layout is told from its shape (``format: auto``) or set by ``format``:

- ``v5``: ``[1, N, 5 + C]`` rows ``cx, cy, w, h, objectness, class probs``;
  score = objectness × class probability;
- ``v8`` (also v9, v11): ``[1, 4 + C, N]`` columns ``cx, cy, w, h, class scores``;
- ``end2end`` (NMS inside: v10, ``nms=True`` exports): ``[1, K, 6]`` rows
  ``x1, y1, x2, y2, score, class``.

Segmentation exports carry ``nm`` mask coefficients after the class scores;
they are skipped (the segmenter role makes masks). Boxes are in input pixels
and are mapped back to the original image by undoing the letterbox. Class
names come from ``names`` in the params or from the export's ``names``
metadata (ultralytics writes a Python dict literal there).
"""

from __future__ import annotations

import ast
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..failures import BackendError, ModelMissingError
from ..hints import Hint
from ..hookspecs import hookimpl
from ..model_sources import ModelSpec, PackageSource, zip_extractor
from ..models import ModelStore
from ..perception.boxes import clip_boxes
from ..types import Detections
from .onnx_session import OnnxModel, RuntimeParams, load_onnx_model
from .onnx_signatures import require
from .staged import StagedDetector

__all__ = [
    "LetterboxInfo",
    "YoloOnnx",
    "YoloOnnxParams",
    "decode_yolo",
    "detect_format",
    "letterbox",
    "letterbox_geometry",
    "names_from_metadata",
]

log = logging.getLogger(__name__)
FORMATS = ("auto", "v5", "v8", "end2end")
PAD_VALUE = 114  # ultralytics' letterbox grey


@dataclass(frozen=True)
class YoloOnnxParams:
    model_path: str = ""  # the ultralytics ONNX export (wins over `model`)
    model: str = ""  # or a model-registry name: the .onnx file in its cache folder
    format: str = "auto"  # auto | v5 | v8 | end2end (auto: from the output shape)
    names: tuple[str, ...] = ()  # class names; default: the export's `names` metadata
    imgsz: int = 640  # input side when the export has dynamic H/W and no `imgsz` metadata
    rect: bool = False  # dynamic-H/W exports only: pad to a multiple of the stride, not a square
    candidate_threshold: float = 0.1  # scores at or below this are never reported
    max_candidates: int = 3000  # best-scoring candidates handed to the core's NMS
    multi_label: bool = False  # every class above the floor per box (ultralytics' multi_label)
    runtime: RuntimeParams = field(default_factory=RuntimeParams)

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {self.format!r}")
        if not 0.0 <= self.candidate_threshold < 1.0:
            raise ValueError(
                f"candidate_threshold: expected a score in [0, 1), got {self.candidate_threshold}"
            )
        if self.imgsz <= 0 or self.max_candidates <= 0:
            raise ValueError("imgsz and max_candidates: expected positive integers")


@dataclass(frozen=True)
class LetterboxInfo:
    """How an image was fitted into the input: ``input = original * gain + (left, top)``."""

    gain: float
    left: int
    top: int
    input_width: int
    input_height: int


def letterbox_geometry(
    height: int,
    width: int,
    size: tuple[int, int],
    *,
    stride: int = 32,
    auto: bool = False,
    scaleup: bool = True,
) -> tuple[LetterboxInfo, tuple[int, int], tuple[int, int, int, int]]:
    """Ultralytics' LetterBox(center=True) arithmetic for an image of ``height`` x ``width``.

    ``size`` is the input (height, width). With ``auto`` the padding is reduced
    to the smallest multiple of ``stride``. Returns (info, resized (w, h),
    padding (top, bottom, left, right)).
    """
    r = min(size[0] / height, size[1] / width)
    if not scaleup:
        r = min(r, 1.0)
    new_w, new_h = int(round(width * r)), int(round(height * r))
    dw, dh = size[1] - new_w, size[0] - new_h
    if auto:
        dw, dh = dw % stride, dh % stride
    top, bottom = int(round(dh / 2 - 0.1)), int(round(dh / 2 + 0.1))
    left, right = int(round(dw / 2 - 0.1)), int(round(dw / 2 + 0.1))
    info = LetterboxInfo(r, left, top, new_w + left + right, new_h + top + bottom)
    return info, (new_w, new_h), (top, bottom, left, right)


def letterbox(
    rgb: np.ndarray,
    size: tuple[int, int],
    *,
    stride: int = 32,
    auto: bool = False,
    scaleup: bool = True,
) -> tuple[np.ndarray, LetterboxInfo]:
    """HxWx3 uint8 → (H_in x W_in x 3 uint8 padded with grey 114, info); see letterbox_geometry."""
    import cv2

    info, (new_w, new_h), (top, bottom, left, right) = letterbox_geometry(
        rgb.shape[0], rgb.shape[1], size, stride=stride, auto=auto, scaleup=scaleup
    )
    if (rgb.shape[1], rgb.shape[0]) != (new_w, new_h):
        rgb = cv2.resize(rgb, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    out = cv2.copyMakeBorder(rgb, top, bottom, left, right, cv2.BORDER_CONSTANT,
                             value=(PAD_VALUE, PAD_VALUE, PAD_VALUE))  # fmt: skip
    return out, info


def detect_format(shape: Sequence[int], num_classes: int | None, nm: int = 0) -> str:
    """Tell v5 / v8 / end2end apart from a concrete output shape ``(1, a, b)``.

    With known ``num_classes`` the sizes decide; without, the anchor axis is
    the long one: ``a < b`` is v8's channels-first layout, 6 columns with at
    most 1000 rows is an end-to-end export, anything else is v5.
    """
    if len(shape) != 3:
        raise BackendError(f"YOLO output: expected rank 3 [1, a, b], got shape {tuple(shape)}")
    _, a, b = (int(v) for v in shape)
    if num_classes is not None:
        if a == 4 + num_classes + nm:
            return "v8"
        if b == 5 + num_classes + nm:
            return "v5"
        if b == 6 + nm:
            return "end2end"
        raise BackendError(
            f"YOLO output {tuple(shape)} fits no layout for {num_classes} classes "
            f"(v8 [1,{4 + num_classes + nm},N], v5 [1,N,{5 + num_classes + nm}], end2end [1,K,6])",
            hints=[
                Hint.fix_input(
                    "set detector.yolo_onnx.names to the model's classes, or .format",
                    "detector.yolo_onnx.names",
                ),
            ],
        )
    if a < b:
        return "v8"
    if b == 6 + nm and a <= 1000:
        return "end2end"
    return "v5"


def decode_yolo(
    output: np.ndarray,
    fmt: str,
    *,
    nm: int = 0,
    threshold: float = 0.1,
    max_candidates: int = 3000,
    multi_label: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One image's raw output → (xyxy (K, 4) input pixels, scores (K,), class ids (K,)).

    Candidates score strictly above ``threshold`` (ultralytics' ``conf``), best first.
    """
    pred = np.asarray(output, dtype=np.float32)[0]
    if fmt == "v8":
        pred = pred.T
    if fmt == "end2end":
        xyxy, scores, classes = pred[:, :4], pred[:, 4], pred[:, 5].astype(np.int64)
        keep = scores > threshold
        xyxy, scores, classes = xyxy[keep], scores[keep], classes[keep]
    else:
        if fmt == "v5":
            class_scores = pred[:, 5 : pred.shape[1] - nm] * pred[:, 4:5]
        else:
            class_scores = pred[:, 4 : pred.shape[1] - nm]
        if multi_label:
            rows, classes = np.nonzero(class_scores > threshold)
        else:
            best = class_scores.argmax(axis=1)
            rows = np.flatnonzero(class_scores[np.arange(len(best)), best] > threshold)
            classes = best[rows]
        scores = class_scores[rows, classes]
        cx, cy, w, h = pred[rows, 0], pred[rows, 1], pred[rows, 2], pred[rows, 3]
        xyxy = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    order = np.argsort(-scores, kind="stable")[:max_candidates]
    return xyxy[order].reshape(-1, 4), scores[order], classes[order].astype(np.int64)


def names_from_metadata(metadata: Mapping[str, str]) -> tuple[str, ...] | None:
    """Class names from ultralytics' ``names`` metadata (``"{0: 'person', ...}"``), or None."""
    raw = metadata.get("names")
    if not raw:
        return None
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError):
        log.warning("YOLO export: cannot parse its names metadata %r", raw[:80])
        return None
    if isinstance(value, dict):
        return tuple(str(value[k]) for k in sorted(value))
    if isinstance(value, (list, tuple)):
        return tuple(str(v) for v in value)
    return None


def _literal(metadata: Mapping[str, str], key: str) -> Any:
    try:
        return ast.literal_eval(metadata[key])
    except (KeyError, ValueError, SyntaxError):
        return None


class YoloOnnx(StagedDetector):
    """Closed-vocabulary detector over an ultralytics ONNX export.

    ``vocabulary`` is ``names`` from the params, else the export's metadata
    once ``load()`` has run (an empty tuple before).
    """

    def __init__(self, params: YoloOnnxParams, models: ModelStore) -> None:
        self.params = params
        self.models = models
        self._model: OnnxModel | None = None
        self._names: tuple[str, ...] = params.names
        self._size = (params.imgsz, params.imgsz)
        self._stride = 32
        self._end2end = False
        self._nm = 0

    @property
    def vocabulary(self) -> tuple[str, ...] | None:
        return self._names

    def _path(self) -> str:
        if self.params.model_path:
            return self.params.model_path
        if self.params.model:
            folder = self.models.require(self.params.model)
            files = sorted(folder.glob("*.onnx"))
            if not files:
                raise ModelMissingError(f"model '{self.params.model}' has no .onnx file")
            return str(files[0])
        return ""

    def load(self) -> None:
        if self._model is not None:
            return
        key = "detector.yolo_onnx.model_path"
        model = load_onnx_model(self._path(), self.params.runtime, key=key)
        inputs, outputs = list(model.inputs.values()), list(model.outputs.values())
        require("yolo_onnx", inputs, outputs, str(model.path))
        meta = model.metadata
        if not self._names:
            self._names = names_from_metadata(meta) or ()
        self._stride = int(_literal(meta, "stride") or 32)
        image = inputs[0]
        height, width = image.static_dim(2), image.static_dim(3)
        imgsz = _literal(meta, "imgsz")
        if height and width:
            self._size = (height, width)
        elif isinstance(imgsz, (list, tuple)) and len(imgsz) == 2:
            self._size = (int(imgsz[0]), int(imgsz[1]))
        args = _literal(meta, "args")
        self._end2end = bool(_literal(meta, "end2end")) or (
            isinstance(args, dict) and bool(args.get("nms"))
        )
        if meta.get("task") == "segment" and len(outputs) > 1:
            self._nm = outputs[1].static_dim(1) or 32
        self._model = model
        warm = np.zeros((1, 3, *self._size), np.float32)
        model.warm_up({image.name: warm}, self.params.runtime.warmup_runs)

    # -- the three stages, separately timed by `vlaskills bench` --

    def _auto(self) -> bool:
        """Stride-minimal padding only where the export accepts any height and width."""
        return self.params.rect and (
            self._model is None or self._model_input().static_dim(2) is None
        )

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 RGB → (1, 3, H_in, W_in) float32 in [0, 1], letterboxed."""
        boxed, _ = letterbox(rgb, self._size, stride=self._stride, auto=self._auto())
        tensor = boxed.transpose(2, 0, 1)[None].astype(np.float32) * np.float32(1 / 255)
        return np.ascontiguousarray(tensor)

    def _model_input(self) -> Any:
        assert self._model is not None
        return next(iter(self._model.inputs.values()))

    def forward(self, tensor: np.ndarray) -> np.ndarray:
        self.load()
        assert self._model is not None
        out = self._model.run({self._model_input().name: tensor})
        return next(iter(out.values()))

    def format_of(self, output: np.ndarray) -> str:
        if self.params.format != "auto":
            return self.params.format
        if self._end2end:
            return "end2end"
        return detect_format(output.shape, len(self._names) or None, self._nm)

    def decode(self, output: np.ndarray, width: int, height: int) -> Detections:
        """Raw output for a ``width`` x ``height`` image → candidates in its pixels."""
        info, _, _ = letterbox_geometry(height, width, self._size, stride=self._stride,
                                        auto=self._auto())  # fmt: skip
        fmt = self.format_of(output)
        xyxy, scores, classes = decode_yolo(
            output, fmt, nm=self._nm, threshold=self.params.candidate_threshold,
            max_candidates=self.params.max_candidates, multi_label=self.params.multi_label,
        )  # fmt: skip
        offset = np.array([info.left, info.top, info.left, info.top], np.float32)
        boxes = clip_boxes((xyxy - offset) / info.gain, width, height)
        return Detections(boxes, scores, tuple(self._label(int(c)) for c in classes))

    def _label(self, class_id: int) -> str:
        if 0 <= class_id < len(self._names):
            return self._names[class_id]
        return f"class_{class_id}"


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "yolo_onnx",
        YoloOnnx,
        params=YoloOnnxParams,
        description="ultralytics YOLO ONNX export (v5, v8/v11, end-to-end); your own weights",
    )


# an ultralytics export the tests decode (AGPL weights: a fixture, never a default)
NUDENET_FIXTURE = ModelSpec(
    name="yolov8n_nudenet_320",
    description="YOLOv8n ultralytics ONNX export, 18 classes (nudenet): a decode fixture",
    license="AGPL-3.0 (nudenet package and Ultralytics weights): test fixture only",
    source=PackageSource(
        "pypi",
        "nudenet",
        "3.4.2",
        "5937dbd84e5d8e5de038f08ffea5a1bb50a08475776bf2b4795914ce0eaf0331",
    ),
    files={"320n.onnx": "c15d8273adad2d0a92f014cc69ab2d6c311a06777a55545f2c4eb46f51911f0f"},
    extract=zip_extractor({"nudenet/320n.onnx": "320n.onnx"}),
    fixture=True,
)


@hookimpl
def register_models(register: Any) -> None:
    register(NUDENET_FIXTURE)
