"""ONNX rewrites run at ``vlaskills models pull``: dynamic image size and INT8 (QDQ).

- :func:`dynamic_image_size`: opset 11 → 13 (per-channel QDQ needs 13) and the
  input's height and width made symbolic. U^2-Net-p's Resizes take their sizes
  from ``Shape`` of the skip tensor, so the graph then runs at any size (a
  multiple of 32 keeps its six poolings exact).
- :func:`quantize_qdq`: onnxruntime static quantisation, QDQ format, per-channel
  int8 weights, uint8 activations, calibrated on tensors the caller supplies
  (real frames: the backends' own pre-processing of them). ``exclude`` keeps
  the named nodes in float32.

The outputs are not byte-reproducible across onnxruntime versions, so their
``ModelSpec.files`` entries are None and the manifest written at pull records
their sha256 (as for the TFJS → ONNX conversions).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

__all__ = ["CALIBRATION_METHODS", "dynamic_image_size", "quantize_qdq"]

OPSET = 13
CALIBRATION_METHODS = ("minmax", "entropy", "percentile")


def dynamic_image_size(source: Path, target: Path, opset: int = OPSET) -> None:
    """Write ``source`` at ``opset`` with every NCHW input's and output's H and W symbolic."""
    import onnx
    from onnx import version_converter

    model = onnx.load(str(source))
    if model.opset_import[0].version < opset:
        model = version_converter.convert_version(model, opset)
    for value in [*model.graph.input, *model.graph.output]:
        dims = value.type.tensor_type.shape.dim
        if len(dims) == 4:
            dims[2].dim_param, dims[3].dim_param = "height", "width"
    del model.graph.value_info[:]  # the fixed-size shapes inferred at export time
    used = {name for node in model.graph.node for name in node.input}
    kept = [t for t in model.graph.initializer if t.name in used]
    del model.graph.initializer[:]
    model.graph.initializer.extend(kept)  # exporter leftovers onnxruntime warns about
    onnx.checker.check_model(model)
    onnx.save(model, str(target))


def quantize_qdq(
    source: Path,
    target: Path,
    tensors: Iterable[np.ndarray],
    *,
    method: str = "minmax",
    exclude: Sequence[str] = (),
    per_channel: bool = True,
    op_types: Sequence[str] = (),
) -> None:
    """Static INT8 quantisation of ``source`` (opset ≥ 13) calibrated on ``tensors``.

    ``tensors``: the model's single input, each a float32 array of its shape.
    ``method``: one of :data:`CALIBRATION_METHODS`. ``op_types``: quantise only
    these node types (empty: every type onnxruntime quantises).
    """
    from onnxruntime.quantization import (
        CalibrationDataReader,
        CalibrationMethod,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process

    methods = {
        "minmax": CalibrationMethod.MinMax,
        "entropy": CalibrationMethod.Entropy,
        "percentile": CalibrationMethod.Percentile,
    }
    if method not in methods:
        raise ValueError(f"method: expected one of {CALIBRATION_METHODS}, got {method!r}")
    import onnx

    name = onnx.load(str(source), load_external_data=False).graph.input[0].name
    batches = [{name: np.asarray(t, np.float32)} for t in tensors]
    if not batches:
        raise ValueError("tensors: expected at least one calibration input, got none")

    class _Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._items = iter(batches)

        def get_next(self) -> dict[str, np.ndarray] | None:
            return next(self._items, None)

    with tempfile.TemporaryDirectory(prefix="vlaskills-quant-") as tmp:
        prepared = Path(tmp) / "prepared.onnx"
        if onnx.load(str(source), load_external_data=False).opset_import[0].version < OPSET:
            from onnx import version_converter  # per-channel DequantizeLinear needs opset 13

            upgraded = Path(tmp) / "opset13.onnx"
            onnx.save(version_converter.convert_version(onnx.load(str(source)), OPSET), upgraded)
            source = upgraded
        # symbolic shape inference needs sympy; onnx's own inference suffices here
        quant_pre_process(str(source), str(prepared), skip_symbolic_shape=True)
        quantize_static(
            str(prepared),
            str(target),
            _Reader(),
            quant_format=QuantFormat.QDQ,
            per_channel=per_channel,
            weight_type=QuantType.QInt8,
            activation_type=QuantType.QUInt8,
            calibrate_method=methods[method],
            nodes_to_exclude=list(exclude),
            op_types_to_quantize=list(op_types) or None,
            extra_options={"CalibTensorRangeSymmetric": False},
        )
