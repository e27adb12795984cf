"""yolo_onnx: ultralytics letterbox and decoding, on hand-built graphs and real YOLOv8n weights."""

from __future__ import annotations

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import sam_decoder_graph, yolo_graph
from vlaskills.failures import BackendError, ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception.boxes import box_iou, select
from vlaskills.perception_plugins.onnx_session import RuntimeParams
from vlaskills.perception_plugins.yolo_onnx import (
    LetterboxInfo,
    YoloOnnx,
    YoloOnnxParams,
    decode_yolo,
    detect_format,
    letterbox,
    letterbox_geometry,
    names_from_metadata,
)

NO_WARMUP = RuntimeParams(providers=("CPUExecutionProvider",), warmup_runs=0)


def _detector(path, **kwargs) -> YoloOnnx:
    det = YoloOnnx(YoloOnnxParams(model_path=str(path), runtime=NO_WARMUP, **kwargs), ModelStore())
    det.load()
    return det


# (image h, w), input (h, w), auto → gain, left, top, input width, input height; by hand from
# r = min(H/h, W/w), new = round(w r), round(h r), pads round(d/2 - 0.1) / round(d/2 + 0.1)
@pytest.mark.parametrize(
    ("image", "size", "auto", "expected"),
    [
        ((480, 640), (640, 640), False, LetterboxInfo(1.0, 0, 80, 640, 640)),
        ((512, 512), (320, 320), False, LetterboxInfo(0.625, 0, 0, 320, 320)),
        ((480, 640), (320, 320), True, LetterboxInfo(0.5, 0, 8, 320, 256)),  # 80 % 32 = 16
        ((640, 480), (640, 640), False, LetterboxInfo(1.0, 80, 0, 640, 640)),
        ((99, 200), (65, 65), False, LetterboxInfo(0.325, 0, 16, 65, 65)),  # 33 rows: 16 + 17
        ((240, 320), (640, 640), False, LetterboxInfo(2.0, 0, 80, 640, 640)),
    ],
)
def test_letterbox_geometry_matches_ultralytics_arithmetic(image, size, auto, expected):
    info, _, (top, bottom, left, right) = letterbox_geometry(*image, size, auto=auto)
    assert info == pytest.approx(expected)
    assert info.input_height == round(image[0] * info.gain) + top + bottom
    assert info.input_width == round(image[1] * info.gain) + left + right


def test_letterbox_pads_grey_114_centred_and_keeps_the_image():
    rgb = np.zeros((240, 320, 3), np.uint8)
    rgb[:, :, 0] = 200
    out, info = letterbox(rgb, (320, 320))
    assert out.shape == (320, 320, 3) and (info.top, info.left) == (40, 0)
    assert (out[:40] == 114).all() and (out[280:] == 114).all()
    assert (out[40:280, :, 0] == 200).all() and (out[40:280, :, 1] == 0).all()


@pytest.mark.parametrize(
    ("shape", "classes", "expected"),
    [
        ((1, 84, 8400), 80, "v8"),
        ((1, 84, 8400), None, "v8"),
        ((1, 25200, 85), 80, "v5"),
        ((1, 25200, 85), None, "v5"),
        ((1, 300, 6), 80, "end2end"),
        ((1, 300, 6), None, "end2end"),
        ((1, 6, 8400), 2, "v8"),  # 2-class v8 is not an end-to-end export
        ((1, 22, 2100), 18, "v8"),  # nudenet's 320n.onnx
        ((1, 116, 8400), 80, None),  # a segmentation head without nm: fits nothing
    ],
)
def test_format_is_told_from_the_output_shape(shape, classes, expected):
    if expected is None:
        with pytest.raises(BackendError, match="fits no layout"):
            detect_format(shape, classes)
    else:
        assert detect_format(shape, classes) == expected
    if classes == 80 and shape[1] == 116:
        assert detect_format(shape, classes, nm=32) == "v8"


def _v8_table() -> np.ndarray:
    table = np.zeros((4 + 3, 16), np.float32)  # anchors outnumber channels, as in real heads
    table[:4, 0], table[4 + 1, 0] = [320, 320, 100, 50], 0.9  # class b
    table[:4, 1], table[4 + 2, 1] = [100, 200, 40, 40], 0.3  # class c
    table[:4, 2], table[4 + 0, 2] = [50, 50, 10, 10], 0.1  # class a, at the floor: dropped
    return table


def test_v8_boxes_map_back_to_original_pixels(tmp_path):
    det = _detector(
        yolo_graph(tmp_path / "v8.onnx", _v8_table(), names=["a", "b", "c"], size=(640, 640))
    )
    assert det.vocabulary == ("a", "b", "c")
    dets = det.detect(np.zeros((240, 320, 3), np.uint8))  # gain 2, 80 rows of padding on top
    assert dets.labels == ("b", "c")
    np.testing.assert_allclose(dets.scores, [0.9, 0.3], rtol=1e-6)
    # (cx ± w/2 - left) / gain, (cy ± h/2 - top) / gain
    np.testing.assert_allclose(dets.xyxy, [[135, 107.5, 185, 132.5], [40, 50, 60, 70]], atol=1e-4)
    assert dets.xyxy.dtype == np.float32


def test_v5_scores_are_objectness_times_class(tmp_path):
    table = np.zeros((4, 5 + 2), np.float32)
    table[0] = [320, 320, 64, 64, 0.5, 0.8, 0.1]  # 0.40 for class x
    table[1] = [320, 320, 64, 64, 0.05, 0.9, 0.9]  # 0.045: below the floor
    det = _detector(yolo_graph(tmp_path / "v5.onnx", table, names=["x", "y"], size=(640, 640)))
    dets = det.detect(np.zeros((640, 640, 3), np.uint8))
    assert dets.labels == ("x",)
    np.testing.assert_allclose(dets.scores, [0.4], rtol=1e-6)
    np.testing.assert_allclose(dets.xyxy, [[288, 288, 352, 352]])


def test_end2end_rows_are_xyxy_score_class(tmp_path):
    table = np.zeros((300, 6), np.float32)
    table[0] = [10, 90, 110, 190, 0.7, 1]
    table[1] = [0, 0, 5, 5, 0.05, 0]
    det = _detector(
        yolo_graph(
            tmp_path / "e2e.onnx",
            table,
            names=["p", "q"],
            size=(640, 640),
            metadata={"args": "{'nms': True}"},
        )
    )
    dets = det.detect(np.zeros((320, 320, 3), np.uint8))  # gain 2, no padding
    assert dets.labels == ("q",)
    np.testing.assert_allclose(dets.xyxy, [[5, 45, 55, 95]])


def test_the_letterbox_grey_reaches_the_model(tmp_path):
    table = np.zeros((4 + 1, 4), np.float32)
    table[:4, 0] = [8, 8, 4, 4]
    path = yolo_graph(tmp_path / "probe.onnx", table, names=["corner"], size=(64, 64), probe=(4, 0))
    det = _detector(path, candidate_threshold=0.0)
    wide = det.detect(np.full((32, 64, 3), 250, np.uint8))  # 16 grey rows on top
    square = det.detect(np.full((64, 64, 3), 250, np.uint8))
    assert wide.scores[0] == pytest.approx(114 / 255, abs=1e-6)
    assert square.scores[0] == pytest.approx(250 / 255, abs=1e-6)


def test_fp16_exports_take_float16_and_return_float32(tmp_path):
    path = yolo_graph(
        tmp_path / "fp16.onnx", _v8_table(), names=["a", "b", "c"], size=(640, 640), dtype="float16"
    )
    det = _detector(path)
    assert det._model is not None and det._model.inputs["images"].dtype == np.float16
    dets = det.detect(np.zeros((240, 320, 3), np.uint8))
    assert dets.labels == ("b", "c") and dets.scores.dtype == np.float32
    np.testing.assert_allclose(dets.xyxy[0], [135, 107.5, 185, 132.5], atol=0.1)


@pytest.mark.parametrize(
    ("threshold", "multi_label", "max_candidates", "expected"),
    [
        (0.1, False, 10, [(0, 1, 0.9), (1, 2, 0.3)]),
        (0.2, True, 10, [(0, 1, 0.9), (0, 0, 0.5), (1, 2, 0.3)]),
        (0.0, False, 1, [(0, 1, 0.9)]),
        (0.95, False, 10, []),
    ],
)
def test_decode_thresholds_labels_and_top_k(threshold, multi_label, max_candidates, expected):
    table = _v8_table()
    table[4 + 0, 0] = 0.5  # a second class on the first box
    xyxy, scores, classes = decode_yolo(
        table[None],
        "v8",
        threshold=threshold,
        multi_label=multi_label,
        max_candidates=max_candidates,
    )
    rows = {(0, 320.0), (1, 100.0)}
    got = [
        (next(r for r, cx in rows if cx == (x1 + x2) / 2), int(c), round(float(s), 3))
        for (x1, _, x2, _), s, c in zip(xyxy, scores, classes, strict=True)
    ]
    assert got == expected


def test_names_come_from_metadata_params_or_class_ids(tmp_path):
    assert names_from_metadata({"names": "{0: 'person', 1: 'bicycle'}"}) == ("person", "bicycle")
    assert names_from_metadata({"names": "['a', 'b']"}) == ("a", "b")
    assert names_from_metadata({"names": "not python"}) is None
    assert names_from_metadata({}) is None
    path = yolo_graph(tmp_path / "n.onnx", _v8_table(), names=["a", "b", "c"], size=(640, 640))
    assert _detector(path, names=("x", "y", "z")).vocabulary == ("x", "y", "z")
    bare = yolo_graph(tmp_path / "bare.onnx", _v8_table(), size=(640, 640))
    det = _detector(bare)
    assert det.vocabulary == ()
    assert det.detect(np.zeros((640, 640, 3), np.uint8)).labels == ("class_1", "class_2")


def test_missing_or_mismatching_files_say_what_to_do(tmp_path):
    with pytest.raises(ModelMissingError, match=r"detector\.yolo_onnx\.model_path"):
        YoloOnnx(YoloOnnxParams(model_path=str(tmp_path / "no.onnx")), ModelStore()).load()
    with pytest.raises(ModelMissingError, match="no ONNX file is set"):
        YoloOnnx(YoloOnnxParams(), ModelStore(tmp_path)).load()
    wrong = sam_decoder_graph(tmp_path / "decoder.onnx")
    with pytest.raises(BackendError, match="ultralytics YOLO detection export signature") as info:
        YoloOnnx(YoloOnnxParams(model_path=str(wrong), runtime=NO_WARMUP), ModelStore()).load()
    assert any(
        h.action == "fix_setup" and "vlaskills models check" in h.args["command"]
        for h in info.value.hints
    )


@pytest.mark.parametrize("kwargs", [{"format": "v9"}, {"candidate_threshold": 1.5}, {"imgsz": 0}])
def test_params_are_validated(kwargs):
    with pytest.raises(ValueError):
        YoloOnnxParams(**kwargs)


# -- real weights: the YOLOv8n export shipped in nudenet 3.4.2 (18 classes, a fixture only) --

# Hand-labelled on scikit-image's astronaut.png (xyxy pixels): her face from the hairline to
# the chin and cheek to ear; her suited body below the chin, without the helmet on the right.
FACE = [178, 74, 272, 182]
BODY = [20, 185, 365, 512]


@pytest.fixture(scope="module")
def nudenet(model_store: ModelStore) -> YoloOnnx:
    det = YoloOnnx(
        YoloOnnxParams(model="yolov8n_nudenet_320", candidate_threshold=0.01, runtime=NO_WARMUP),
        model_store,
    )
    det.load()
    return det


def _best(dets, label: str) -> np.ndarray:
    hits = dets[np.array([lb == label for lb in dets.labels], bool)]
    assert len(hits), f"no {label} candidate"
    return hits.xyxy[int(np.argmax(hits.scores))]


@pytest.mark.model
def test_real_yolov8n_finds_the_face_where_labelled(nudenet, astronaut):
    assert nudenet.format_of(nudenet.forward(nudenet.preprocess(astronaut.rgb))) == "v8"
    assert len(nudenet.vocabulary or ()) == 18 and nudenet._size == (320, 320)
    dets = select(nudenet.detect(astronaut.rgb), 0.25, 0.45, 10)
    assert dets.labels[0] == "FACE_FEMALE" and dets.scores[0] > 0.5
    assert box_iou(dets.xyxy[:1], np.array([FACE], np.float32))[0, 0] >= 0.6


@pytest.mark.model
def test_real_yolov8n_body_candidates_lie_on_the_body(nudenet, astronaut):
    # this model knows body parts only (its clothed-torso class scores 0.02 on the
    # astronaut): the best candidate of each must still lie on the suit, not the face
    dets = nudenet.detect(astronaut.rgb)
    for label in ("FEMALE_BREAST_COVERED",):
        x1, y1, x2, y2 = _best(dets, label)
        cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
        assert BODY[0] <= cx <= BODY[2] and BODY[1] <= cy <= BODY[3], label
        assert box_iou(np.array([[x1, y1, x2, y2]]), np.array([FACE], np.float32))[0, 0] < 0.1


@pytest.mark.model
@pytest.mark.parametrize("rect", [False, True])
def test_real_yolov8n_boxes_follow_the_image_through_any_letterbox(model_store, astronaut, rect):
    det = YoloOnnx(
        YoloOnnxParams(model="yolov8n_nudenet_320", rect=rect, runtime=NO_WARMUP), model_store
    )
    canvas = np.full((600, 800, 3), 60, np.uint8)  # the photo pasted at x=150, y=40
    canvas[40:552, 150:662] = astronaut.rgb
    face = _best(select(det.detect(canvas), 0.25, 0.45, 5), "FACE_FEMALE")
    if rect:
        assert det.preprocess(canvas).shape == (1, 3, 256, 320)  # 240 rows, padded to 256
    shifted = np.array([FACE], np.float32) + np.array([150, 40, 150, 40], np.float32)
    assert box_iou(face[None], shifted)[0, 0] >= 0.6
