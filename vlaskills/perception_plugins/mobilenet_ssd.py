"""``mobilenet_ssd`` detector: SSD MobileNet on the CPU.

Two models behind one backend:

- default: MediaPipe's SSD MobileNetV2 trained on 23 Open Images classes
  (model ``ssd_mobilenetv2_oidv4``), run with onnxruntime. Pre-processing and
  decoding follow MediaPipe's ``object_detection_oid_v4`` graph: the image is
  stretched to 300x300, scaled to [-1, 1], and boxes are decoded against its
  SSD anchors with sigmoid class scores (class 0 is background).
- classic Caffe ``MobileNetSSD_deploy`` (20 VOC classes) when the user sets
  ``prototxt`` and ``caffemodel``; it runs on cv2.dnn and needs an OpenCV
  with the Caffe importer (4.x; 5.x removed it).
"""

from __future__ import annotations

import re
import tarfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import BackendError, ModelMissingError
from ..hints import Hint
from ..hookspecs import hookimpl
from ..model_sources import ModelSpec, PackageSource, convert_tflite, tar_member
from ..models import ModelStore
from ..perception.boxes import clip_boxes
from ..perception.ssd_anchors import BoxCoder, SsdAnchorOptions, decode_boxes, ssd_anchors
from ..schema import doc, one_of
from ..types import Detections
from .onnx_session import check_threads, create_session
from .staged import StagedDetector

OIDV4_ANCHORS = SsdAnchorOptions(
    input_size_height=300,
    input_size_width=300,
    min_scale=0.2,
    max_scale=0.95,
    strides=(16, 32, 64, 128, 256, 512),
    aspect_ratios=(1.0, 2.0, 0.5, 3.0, 0.3333),
    reduce_boxes_in_lowest_layer=True,
)

# the model's label map (labelmap.txt in the model cache, pinned by sha256); index 0 is "???"
OIDV4_LABELS = (
    "???",
    "Bicycle",
    "Boot",
    "Laptop",
    "Person",
    "Chair",
    "Cattle",
    "Desk",
    "Cat",
    "Computer mouse",
    "Computer monitor",
    "Box",
    "Mug",
    "Coffee cup",
    "Stationary bicycle",
    "Table",
    "Bottle",
    "High heels",
    "Vehicle",
    "Footwear",
    "Dog",
    "Book",
    "Camera",
    "Car",
)

VOC_LABELS = (
    "background",
    "aeroplane",
    "bicycle",
    "bird",
    "boat",
    "bottle",
    "bus",
    "car",
    "cat",
    "chair",
    "cow",
    "diningtable",
    "dog",
    "horse",
    "motorbike",
    "person",
    "pottedplant",
    "sheep",
    "sofa",
    "train",
    "tvmonitor",
)


_ONNX_FILES = {"fp32": "ssd_mobilenetv2_oidv4.onnx", "int8": "ssd_mobilenetv2_oidv4_int8.onnx"}


@dataclass(frozen=True)
class MobileNetSSDParams:
    model: str = doc("ssd_mobilenetv2_oidv4", help="model-registry name of the default model")
    prototxt: str = doc("", help="path to MobileNetSSD_deploy.prototxt (classic Caffe model)")
    caffemodel: str = doc("", help="path to MobileNetSSD_deploy.caffemodel")
    candidate_threshold: float = doc(
        0.15, help="raw scores below this are never reported, even as evidence"
    )
    providers: tuple[str, ...] = doc(
        ("CPUExecutionProvider",), help="onnxruntime execution providers, in order"
    )
    threads: int = doc(0, help="0: onnxruntime decides")
    precision: str = one_of(
        "fp32", lambda: tuple(_ONNX_FILES), help="fp32, or int8 (QDQ, from pull; docs/speed.md)"
    )

    def __post_init__(self) -> None:
        check_threads(self.threads)
        if self.precision not in _ONNX_FILES:
            raise ValueError(
                f"precision: expected one of {tuple(_ONNX_FILES)}, got {self.precision!r}"
            )


class MobileNetSSD(StagedDetector):
    """SSD MobileNet detector (closed vocabulary)."""

    def __init__(self, params: MobileNetSSDParams, models: ModelStore) -> None:
        self.params = params
        self.models = models
        self._caffe = bool(params.prototxt or params.caffemodel)
        self._runner: Any = None
        self._labels = VOC_LABELS if self._caffe else OIDV4_LABELS
        self.vocabulary: tuple[str, ...] | None = self._labels[1:]
        self._anchors = ssd_anchors(OIDV4_ANCHORS)
        self._coder = BoxCoder()

    def load(self) -> None:
        if self._runner is not None:
            return
        if self._caffe:
            self._runner = _load_caffe(Path(self.params.prototxt), Path(self.params.caffemodel))
            return
        folder = self.models.require(self.params.model)
        session = create_session(
            folder / _ONNX_FILES[self.params.precision], self.params.providers, self.params.threads
        )
        self._input = session.get_inputs()[0].name
        self._runner = session

    # -- the three stages, separately timed by `vlaskills bench` --

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """HxWx3 uint8 → (1, 3, 300, 300) float32 in [-1, 1] (stretched, like MediaPipe)."""
        import cv2

        resized = cv2.resize(rgb, (300, 300), interpolation=cv2.INTER_LINEAR)
        if self._caffe:  # Caffe MobileNet-SSD: BGR, (x - 127.5) * 0.007843
            resized = resized[:, :, ::-1]
        # one NCHW float copy, then scale in place: a third of the time of chained temporaries
        tensor = resized.transpose(2, 0, 1)[None].astype(np.float32, order="C")
        np.multiply(tensor, np.float32(1 / 127.5), out=tensor)
        np.subtract(tensor, np.float32(1.0), out=tensor)
        return tensor

    def forward(self, tensor: np.ndarray) -> list[np.ndarray]:
        self.load()
        if self._caffe:
            self._runner.setInput(tensor)
            return [self._runner.forward()]
        outputs: list[np.ndarray] = self._runner.run(None, {self._input: tensor})
        return outputs

    def decode(self, outputs: list[np.ndarray], width: int, height: int) -> Detections:
        if self._caffe:
            return decode_caffe_ssd(outputs[0], width, height, self.params.candidate_threshold)
        raw = next(o for o in outputs if o.shape[-1] == 4)[0]
        logits = next(o for o in outputs if o.shape[-1] != 4)[0]
        # sigmoid(x) >= t  <=>  x >= logit(t): threshold the logits, exponentiate survivors
        floor = float(np.clip(self.params.candidate_threshold, 1e-6, 1 - 1e-6))
        # every (anchor, class) above the floor is a candidate: the core's class-aware NMS
        # then keeps "Mug" and "Coffee cup" apart, so a query for either can find it
        anchor_idx, class_idx = np.nonzero(logits[:, 1:] >= np.log(floor / (1 - floor)))
        scores = 1.0 / (1.0 + np.exp(-logits[anchor_idx, class_idx + 1]))  # column 0: background
        boxes = decode_boxes(raw[anchor_idx], self._anchors[anchor_idx], self._coder)
        boxes *= np.array([width, height, width, height], dtype=np.float32)
        return Detections(
            xyxy=clip_boxes(boxes, width, height),
            scores=scores,
            labels=tuple(self._labels[c + 1] for c in class_idx),
        )


def decode_caffe_ssd(output: np.ndarray, width: int, height: int, floor: float) -> Detections:
    """Caffe DetectionOutput rows (image_id, label, score, x1, y1, x2, y2 normalised)."""
    rows = np.asarray(output, dtype=np.float32).reshape(-1, 7)
    rows = rows[(rows[:, 2] >= floor) & (rows[:, 1] >= 1) & (rows[:, 1] < len(VOC_LABELS))]
    boxes = rows[:, 3:7] * np.array([width, height, width, height], dtype=np.float32)
    return Detections(
        clip_boxes(boxes, width, height), rows[:, 2], tuple(VOC_LABELS[int(c)] for c in rows[:, 1])
    )


def _load_caffe(prototxt: Path, caffemodel: Path) -> Any:
    import cv2

    for path, what in ((prototxt, "prototxt"), (caffemodel, "caffemodel")):
        if not path.is_file():
            raise ModelMissingError(
                f"detector.mobilenet_ssd.{what}: file {path} does not exist",
                hints=[
                    Hint.fix_setup(
                        "",
                        "set both detector.mobilenet_ssd.prototxt and .caffemodel "
                        "to the MobileNetSSD_deploy files",
                    )
                ],
            )
    if not hasattr(cv2.dnn, "readNetFromCaffe"):
        raise BackendError(
            f"the installed OpenCV {cv2.__version__} has no Caffe importer (removed in 5.x)",
            hints=[
                Hint.fix_setup(
                    "pip install 'opencv-python-headless<5'",
                    "install OpenCV to run Caffe MobileNet-SSD models",
                ),
            ],
        )
    try:
        return cv2.dnn.readNetFromCaffe(str(prototxt), str(caffemodel))
    except cv2.error as exc:
        raise BackendError(f"OpenCV cannot read the Caffe model {caffemodel}: {exc}") from exc


@hookimpl
def register_detectors(register: Any) -> None:
    register(
        "mobilenet_ssd",
        MobileNetSSD,
        params=MobileNetSSDParams,
        models=("ssd_mobilenetv2_oidv4",),
        description=f"SSD MobileNetV2, {len(OIDV4_LABELS) - 1} Open Images classes, CPU "
        "(Apache-2.0; or Caffe VOC)",
    )


# --- the model: sliced out of MediaPipe Objectron's npm package, converted to ONNX ------


def _extract_objectron_ssd(archive: Path, dest: Path) -> None:
    """Slice the SSD model and label map out of MediaPipe's packed asset blob, then convert.

    The loader script lists each packed file's byte range; reading the ranges
    from it (rather than hard-coding them) keeps the slicing honest.
    """
    with tarfile.open(archive) as tar:
        loader = tar_member(tar, "package/objectron_solution_packed_assets_loader.js").decode()
        blob = tar_member(tar, "package/objectron_solution_packed_assets.data")
    ranges = {
        Path(m.group(1)).name: (int(m.group(2)), int(m.group(3)))
        for m in re.finditer(
            r'"filename":\s*"([^"]+)",\s*"start":\s*(\d+),\s*"end":\s*(\d+)', loader
        )
    }
    for wanted, target in (
        ("object_detection_ssd_mobilenetv2_oidv4_fp16.tflite", "ssd_mobilenetv2_oidv4_fp16.tflite"),
        ("object_detection_oidv4_labelmap.txt", "labelmap.txt"),
    ):
        if wanted not in ranges:
            raise BackendError(f"{archive.name}: packed assets do not list {wanted}")
        start, end = ranges[wanted]
        (dest / target).write_bytes(blob[start:end])
    convert_tflite(dest / "ssd_mobilenetv2_oidv4_fp16.tflite", dest / _ONNX_FILES["fp32"])
    _quantize_ssd(dest / _ONNX_FILES["fp32"], dest / _ONNX_FILES["int8"])


def _quantize_ssd(source: Path, target: Path) -> None:
    """INT8 QDQ copy, calibrated on the real calibration photos and their mirror images."""
    from ..convert.calibration import calibration_frames
    from ..convert.quantize import quantize_qdq

    detector = MobileNetSSD(MobileNetSSDParams(), ModelStore(target.parent, specs={}))
    frames = calibration_frames()
    tensors = [detector.preprocess(f) for f in frames + [f[:, ::-1] for f in frames]]
    quantize_qdq(source, target, tensors, method="minmax")


SSD_MODEL = ModelSpec(
    name="ssd_mobilenetv2_oidv4",
    description=f"SSD MobileNetV2 detector, {len(OIDV4_LABELS) - 1} Open Images classes "
    "(MediaPipe Objectron)",
    license="Apache-2.0",
    source=PackageSource(
        "npm",
        "@mediapipe/objectron",
        "0.4.1675468480",
        "fc3e37b326b05e8f596099c90b3e0931b05a56cd3160b9ac450b621794bac94c",
    ),
    files={
        "ssd_mobilenetv2_oidv4_fp16.tflite": (
            "d0a5255bf8c4f5a0bc4240741a76c41d5e939f7655078f945f50ab53a9375da6"
        ),
        "labelmap.txt": "c148336a65f673013609a923fdcbdeec0f49df935045029c3746a3828a0e80e0",
        _ONNX_FILES["fp32"]: None,
        _ONNX_FILES["int8"]: None,  # made at pull: QDQ, calibrated on real photos
    },
    extract=_extract_objectron_ssd,
)


@hookimpl
def register_models(register: Any) -> None:
    register(SSD_MODEL)
