"""Pull-time ONNX rewrites on the real u2netp graph: any input size, INT8 QDQ recorded."""

import json

import numpy as np
import pytest

from vlaskills.convert.quantize import dynamic_image_size, quantize_qdq
from vlaskills.models import MANIFEST
from vlaskills.perception_plugins.onnx_session import create_session
from vlaskills.perception_plugins.u2netp import input_side

pytestmark = pytest.mark.model


def test_the_dynamic_graph_matches_the_original_at_320_and_runs_at_other_sizes(
    model_store, tmp_path
):
    folder = model_store.require("u2netp")
    dynamic_image_size(folder / "u2netp.onnx", tmp_path / "dynamic.onnx")
    original = create_session(folder / "u2netp.onnx", ("CPUExecutionProvider",), 0)
    dynamic = create_session(tmp_path / "dynamic.onnx", ("CPUExecutionProvider",), 0)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1, 3, 320, 320)).astype(np.float32)
    name = original.get_inputs()[0].name
    np.testing.assert_allclose(
        dynamic.run(None, {name: x})[0], original.run(None, {name: x})[0], atol=1e-5
    )
    # the Resizes take their sizes from Shape: every side output follows the input
    for height, width in [(160, 160), (96, 224)]:
        y = rng.standard_normal((1, 3, height, width)).astype(np.float32)
        assert all(o.shape == (1, 1, height, width) for o in dynamic.run(None, {name: y}))
    with pytest.raises(Exception, match=r"(?i)dimension|shape|invalid"):
        original.run(None, {name: y})  # the shipped graph is fixed at 320


def test_the_pulled_int8_model_is_qdq_and_pinned_by_the_manifest(model_store):
    import onnx

    from vlaskills.model_sources import sha256_file

    folder = model_store.require("u2netp")
    ops = {n.op_type for n in onnx.load(str(folder / "u2netp_int8.onnx")).graph.node}
    assert {"QuantizeLinear", "DequantizeLinear"} <= ops
    recorded = json.loads((folder / MANIFEST).read_text())["files"]
    for name in ("u2netp_dynamic.onnx", "u2netp_int8.onnx"):
        assert recorded[name] == sha256_file(folder / name)


def test_an_unknown_calibration_method_is_refused(tmp_path):
    with pytest.raises(ValueError, match="expected one of"):
        quantize_qdq(tmp_path / "a.onnx", tmp_path / "b.onnx", [], method="median")


@pytest.mark.parametrize(
    ("width", "height", "low", "high", "side"),
    [
        (40, 20, 160, 320, 160),  # small crop: the floor
        (170, 90, 160, 320, 192),  # its longer side, rounded up to 32
        (600, 400, 160, 320, 320),  # large crop: the ceiling
        (40, 20, 320, 320, 320),  # the default: always 320
    ],
)
def test_input_side_rule(width, height, low, high, side):
    assert input_side(width, height, low, high) == side
