"""`vlaskills models check`: an ONNX file against each backend's expected signature."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import (
    clip_text_graph,
    clip_vision_graph,
    grounding_dino_graph,
    sam_decoder_graph,
    sam_encoder_graph,
    signature_only,
    yolo_graph,
)
from vlaskills.failures import ConfigError, InputError
from vlaskills.model_check import check_model, format_report, read_signature
from vlaskills.models import ModelStore

SEQ = ["batch_size", "seq_len"]
GDINO_INPUTS = [
    ("img", "float32", ["batch_size", 3, "height", "width"]),
    ("input_ids", "int64", SEQ),
    ("attention_mask", "bool", SEQ),
    ("position_ids", "int64", SEQ),
    ("token_type_ids", "int64", SEQ),
    ("text_token_mask", "bool", [*SEQ, "seq_len"]),
]
GDINO_OUTPUTS = [
    ("logits", "float32", ["batch_size", 900, 256]),
    ("boxes", "float32", ["batch_size", 900, 4]),
]
DECODER_INPUTS = [
    ("image_embeddings", "float32", [1, 256, 64, 64]),
    ("point_coords", "float32", [1, "num_points", 2]),
    ("point_labels", "float32", [1, "num_points"]),
    ("mask_input", "float32", [1, 1, 256, 256]),
    ("has_mask_input", "float32", [1]),
    ("orig_im_size", "float32", [2]),
]
DECODER_OUTPUTS = [
    ("masks", "float32", [1, 4, "h", "w"]),
    ("iou_predictions", "float32", [1, 4]),
    ("low_res_masks", "float32", [1, 4, 256, 256]),
]


@pytest.mark.parametrize(
    ("build", "role", "signature"),
    [
        (
            lambda p: yolo_graph(p, np.zeros((84, 8400), np.float32), size=(640, 640)),
            "detector",
            "yolo_onnx",
        ),
        (
            lambda p: grounding_dino_graph(p, {}, np.zeros((900, 4))),
            "detector",
            "grounding_dino_onnx",
        ),
        (
            lambda p: grounding_dino_graph(p, {}, np.zeros((900, 4)), image_name="image"),
            "grounding_dino_onnx",
            "grounding_dino_onnx",
        ),
        (sam_encoder_graph, "sam_onnx", "sam_onnx.encoder"),
        (
            lambda p: sam_encoder_graph(p, hwc=True, name="input_image"),
            "segmenter",
            "sam_onnx.encoder_hwc",
        ),
        (sam_decoder_graph, "sam_onnx", "sam_onnx.decoder"),
        (lambda p: sam_decoder_graph(p, batched=True), "sam_onnx.decoder", "sam_onnx.decoder"),
        (clip_vision_graph, "clip_onnx", "clip_onnx.vision"),
        (
            lambda p: clip_text_graph(p, [1, 2, 3], attention_mask=True),
            "clip_onnx",
            "clip_onnx.text",
        ),
        (lambda p: clip_text_graph(p, [1, 2, 3], hf=False), "verifier", "clip_onnx.text"),
    ],
)
def test_signature_graphs_pass_their_backend(tmp_path, build, role, signature):
    report = check_model(build(tmp_path / "m.onnx"), role)
    assert report.ok, format_report(report)
    assert report.signature == signature and report.differences == ()


@pytest.mark.model
@pytest.mark.parametrize(
    ("model", "file", "role", "signature"),
    [
        ("yolov8n_nudenet_320", "320n.onnx", "detector", "yolo_onnx"),
        ("ssd_mobilenetv2_oidv4", "ssd_mobilenetv2_oidv4.onnx", "mobilenet_ssd", "mobilenet_ssd"),
        ("u2netp", "u2netp.onnx", "segmenter", "u2netp"),
    ],
)
def test_real_model_files_pass(model_store: ModelStore, model, file, role, signature):
    report = check_model(model_store.require(model) / file, role)
    assert report.ok and report.signature == signature, format_report(report)


def _replace(specs, name, new):
    return [new if spec[0] == name else spec for spec in specs]


@pytest.mark.parametrize(
    ("inputs", "outputs", "role", "where", "expected", "found"),
    [
        # wrong input name
        (
            _replace(DECODER_INPUTS, "point_coords", ("coords", "float32", [1, "n", 2])),
            DECODER_OUTPUTS,
            "sam_onnx.decoder",
            "input 'point_coords'",
            "named 'point_coords'",
            "'coords'",
        ),
        # wrong rank
        (
            _replace(
                DECODER_INPUTS, "image_embeddings", ("image_embeddings", "float32", [256, 64, 64])
            ),
            DECODER_OUTPUTS,
            "sam_onnx.decoder",
            "input 'image_embeddings'",
            "rank 4",
            "rank 3",
        ),
        # wrong dtype
        (
            _replace(GDINO_INPUTS, "input_ids", ("input_ids", "float32", SEQ)),
            GDINO_OUTPUTS,
            "grounding_dino_onnx",
            "input 'input_ids'",
            "dtype int64 or int32",
            "dtype float32",
        ),
        # an axis the backend varies, fixed at export
        (
            _replace(DECODER_INPUTS, "point_coords", ("point_coords", "float32", [1, 5, 2])),
            DECODER_OUTPUTS,
            "sam_onnx.decoder",
            "input 'point_coords' axis 1",
            "dynamic axis",
            "fixed size 5",
        ),
        # a wrong fixed size
        (
            _replace(
                DECODER_INPUTS,
                "image_embeddings",
                ("image_embeddings", "float32", [1, 128, 64, 64]),
            ),
            DECODER_OUTPUTS,
            "sam_onnx.decoder",
            "input 'image_embeddings' axis 1",
            "size 256",
            "size 128",
        ),
        # an input the backend cannot feed
        (
            [*GDINO_INPUTS, ("pixel_mask", "int64", ["batch_size", "h", "w"])],
            GDINO_OUTPUTS,
            "grounding_dino_onnx",
            "input 'pixel_mask'",
            "no such input",
            "an extra input",
        ),
        # a missing output
        (
            GDINO_INPUTS,
            GDINO_OUTPUTS[:1],
            "grounding_dino_onnx",
            "output 'boxes'",
            "named 'boxes'",
            "'logits'",
        ),
    ],
)
def test_mismatches_are_rejected_and_named(tmp_path, inputs, outputs, role, where, expected, found):
    report = check_model(signature_only(tmp_path / "bad.onnx", inputs, outputs), role)
    assert not report.ok
    listed = [str(d) for d in report.differences]
    diff = next((d for d in report.differences if d.where == where), None)
    assert diff is not None and expected in diff.expected and found in diff.found, listed
    # a renamed input is also an unknown one; otherwise exactly the one difference
    assert len(listed) == (2 if "named" in expected and "input" in where else 1), listed
    text = format_report(report)
    assert "does NOT match" in text and f"✗ {diff}" in text and "to fix:" in text
    assert where in [d["where"] for d in json.loads(json.dumps(report.to_json()))["differences"]]


def test_a_role_tries_every_signature_and_reports_the_closest(tmp_path):
    path = signature_only(
        tmp_path / "gd.onnx",
        _replace(GDINO_INPUTS, "img", ("image", "float16", [1, 3, 800, 1200])),
        GDINO_OUTPUTS,
    )
    report = check_model(path, "detector")
    assert report.ok and report.signature == "grounding_dino_onnx"  # alias name, FP16, fixed HW
    assert set(report.tried) >= {"yolo_onnx", "grounding_dino_onnx"}
    assert report.tried["yolo_onnx"] > 0


def test_inputs_that_are_initialisers_are_not_counted(tmp_path):
    inputs, outputs = read_signature(sam_decoder_graph(tmp_path / "d.onnx"))
    assert [i.name for i in inputs][:2] == ["image_embeddings", "point_coords"]
    assert len(inputs) == 6 and [o.name for o in outputs] == [
        "masks",
        "iou_predictions",
        "low_res_masks",
    ]
    assert inputs[1].shape == (1, "num_points", 2)


def test_unusable_requests_fail_clearly(tmp_path):
    with pytest.raises(ConfigError, match=r"sam_onnx\.decoder"):
        check_model(sam_decoder_graph(tmp_path / "d.onnx"), "sam")
    with pytest.raises(InputError, match="does not exist"):
        check_model(tmp_path / "none.onnx", "detector")
    (tmp_path / "junk.onnx").write_bytes(b"\x00not a model at all")
    with pytest.raises(InputError, match="not an ONNX model"):
        check_model(tmp_path / "junk.onnx", "detector")
