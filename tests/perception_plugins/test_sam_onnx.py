"""sam_onnx: SAM's resize, coordinates, mask upscaling and selection on signature graphs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import sam_decoder_graph, sam_encoder_graph, yolo_graph
from vlaskills.failures import BackendError, ModelMissingError
from vlaskills.perception.masks import box_masks
from vlaskills.perception_plugins.onnx_session import RuntimeParams
from vlaskills.perception_plugins.sam_onnx import (
    SamOnnx,
    SamOnnxParams,
    apply_coords,
    box_prompts,
    point_prompts,
    preprocess_shape,
    select_masks,
    upscale_masks,
)
from vlaskills.types import Frame

CPU = RuntimeParams(providers=("CPUExecutionProvider",), warmup_runs=0)
BOX = np.array([[100, 50, 300, 200]], np.float32)


@pytest.mark.parametrize(
    ("size", "expected"),
    [
        ((480, 640), (768, 1024)),
        ((640, 480), (1024, 768)),
        ((1500, 2250), (683, 1024)),
        ((1024, 1024), (1024, 1024)),
        ((100, 1000), (102, 1024)),
    ],
)
def test_longest_side_resize_shape(size, expected):
    assert preprocess_shape(*size) == expected


def test_coordinates_scale_per_axis_to_the_resized_image():
    np.testing.assert_allclose(
        apply_coords([[640, 480], [320, 240]], (480, 640)), [[1024, 768], [512, 384]]
    )
    # 1500x2250 → 683x1024: x by 1024/2250, y by 683/1500 (not the same factor)
    np.testing.assert_allclose(apply_coords([[2250, 1500]], (1500, 2250)), [[1024, 683]])
    coords, labels = box_prompts(BOX, (480, 640))
    np.testing.assert_allclose(coords, [[[160, 80], [480, 320]]])
    np.testing.assert_array_equal(labels, [[2, 3]])
    coords, labels = point_prompts(np.array([[400, 300]]), np.array([1]), (480, 640))
    np.testing.assert_allclose(coords, [[[640, 480], [0, 0]]])  # the padding point
    np.testing.assert_array_equal(labels, [[1, -1]])


def test_low_res_masks_upscale_onto_the_original_pixels():
    low = np.full((1, 1, 256, 256), -4.0, np.float32)
    low[0, 0, 40:80, 80:160] = 4.0  # 1024 frame: x 320..640, y 160..320 → 480x640: ×0.625
    up = upscale_masks(low, (480, 640))
    assert up.shape == (1, 1, 480, 640)
    inside = box_masks(np.array([[200, 100, 400, 200]]), 480, 640)[0]
    mask = up[0, 0] > 0
    core = box_masks(np.array([[201, 101, 399, 199]]), 480, 640)[0]
    hull = box_masks(np.array([[199, 99, 401, 201]]), 480, 640)[0]
    assert (mask[core]).all() and not (mask & ~hull).any()  # within a pixel of the box
    assert abs(int(mask.sum()) - int(inside.sum())) <= 2 * (200 + 100)


@pytest.mark.parametrize(
    ("iou", "multimask", "expected"),
    [
        ([[0.5, 0.7, 0.9, 0.8]], True, 2),
        ([[0.5, 0.7, 0.9, 0.8]], False, 0),
        ([[0.99, 0.7, 0.6, 0.8]], True, 3),  # output 0 never competes in multimask mode
        ([[0.4]], True, 0),
        ([[0.2, 0.9, 0.1]], True, 1),
    ],
)
def test_mask_selection_by_predicted_iou(iou, multimask, expected):
    iou = np.array(iou, np.float32)
    masks = np.arange(iou.shape[1], dtype=np.float32).reshape(1, -1, 1, 1) * np.ones((1, 1, 2, 2))
    chosen, score = select_masks(masks, iou, multimask)
    assert chosen[0, 0, 0] == expected and score[0] == iou[0, expected]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sam")
    return {
        "encoder": sam_encoder_graph(folder / "encoder.onnx"),
        "encoder_hwc": sam_encoder_graph(folder / "encoder_hwc.onnx", hwc=True, name="input_image"),
        "decoder": sam_decoder_graph(folder / "decoder.onnx"),
        "decoder_batched": sam_decoder_graph(folder / "decoder_b.onnx", batched=True),
    }


def _sam(files, encoder="encoder", decoder="decoder", **kwargs) -> SamOnnx:
    params = SamOnnxParams(
        encoder_path=str(files[encoder]), decoder_path=str(files[decoder]), runtime=CPU, **kwargs
    )
    sam = SamOnnx(params)
    sam.load()
    return sam


def _extent(mask: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


FRAME = Frame(rgb=np.full((480, 640, 3), 90, np.uint8))


@pytest.mark.parametrize(
    ("kwargs", "extent"),
    [
        ({"box_multimask": True}, (100, 50, 299, 199)),  # best IoU: the rectangle itself
        # single-mask output: the rectangle grown by 48 px (1024 frame) = 30 px here
        ({"box_multimask": False, "clip_to_box": False}, (70, 20, 329, 229)),
        ({"box_multimask": False}, (100, 50, 299, 199)),  # ... cut back to the box
        ({"box_multimask": True, "mask_source": "masks"}, (100, 50, 299, 199)),
    ],
)
def test_box_prompt_masks_land_on_the_box(files, kwargs, extent):
    masks = _sam(files, **kwargs).segment(FRAME, BOX)
    assert masks.shape == (1, 480, 640) and masks.dtype == np.bool_
    assert _extent(masks[0]) == extent


def test_point_prompt_chooses_among_multimask_outputs(files):
    mask, score = _sam(files).segment_points(FRAME, np.array([[400, 300]]), np.array([1]))
    assert score == pytest.approx(0.9)
    assert _extent(mask) == (380, 280, 419, 319)  # ±32 px in the 1024 frame = ±20 px here


def test_one_embedding_per_frame_and_all_boxes_in_one_batch(files):
    boxes = np.array([[100, 50, 300, 200], [400, 300, 500, 450], [0, 0, 64, 48]], np.float32)
    looped, batched = _sam(files), _sam(files, decoder="decoder_batched")
    a, b = looped.segment(FRAME, boxes), batched.segment(FRAME, boxes)
    np.testing.assert_array_equal(a, b)
    assert (looped.decoder_runs, batched.decoder_runs) == (3, 1)  # fixed prompt axis: per box
    batched.segment(FRAME, boxes[:1])
    assert batched.encoder_runs == 1  # the same frame: embedding reused
    batched.segment(Frame(rgb=FRAME.rgb, stamp_ns=10**9), boxes[:1])
    assert batched.encoder_runs == 2  # a new frame (stamp) with the same pixels
    reused = np.full((480, 640, 3), 10, np.uint8)
    frame = Frame(rgb=reused)
    batched.segment(frame, boxes[:1])
    reused[:] = 200  # a driver writing the next image into the same buffer
    batched.segment(frame, boxes[:1])
    assert batched.encoder_runs == 4
    assert batched.segment(FRAME, np.zeros((0, 4))).shape == (0, 480, 640)


def test_encoder_inputs_for_both_export_layouts(files):
    rgb = np.full((480, 640, 3), 200, np.uint8)
    nchw = _sam(files).preprocess(rgb)
    assert nchw.shape == (1, 3, 1024, 1024)
    np.testing.assert_allclose(
        nchw[0, :, :768].mean(axis=(1, 2)),
        (200 - np.array([123.675, 116.28, 103.53])) / [58.395, 57.12, 57.375],
        rtol=1e-5,
    )
    assert not nchw[0, :, 768:].any()  # zero padding below the image
    hwc_sam = _sam(files, encoder="encoder_hwc")
    hwc = hwc_sam.preprocess(rgb)
    assert hwc.shape == (768, 1024, 3) and np.allclose(hwc, 200)
    assert _extent(hwc_sam.segment(FRAME, BOX)[0]) == (100, 50, 299, 199)


def test_numpy_upscaling_matches_the_exports_own(files, tmp_path):
    sam = _sam(files, mask_source="masks")
    logits_low, _ = _sam(files)._decode(
        sam.embedding(FRAME), *box_prompts(BOX, (480, 640)), (480, 640)
    )
    logits_full, _ = sam._decode(sam.embedding(FRAME), *box_prompts(BOX, (480, 640)), (480, 640))
    np.testing.assert_allclose(upscale_masks(logits_low, (480, 640)), logits_full, atol=1e-4)


def test_wrong_or_missing_files_are_named(files, tmp_path):
    with pytest.raises(ModelMissingError, match=r"segmenter\.sam_onnx\.encoder_path"):
        SamOnnx(SamOnnxParams(decoder_path=str(files["decoder"]))).load()
    yolo = yolo_graph(tmp_path / "y.onnx", np.zeros((5, 8), np.float32), size=(64, 64))
    params = SamOnnxParams(encoder_path=str(files["encoder"]), decoder_path=str(yolo), runtime=CPU)
    with pytest.raises(BackendError, match="point_coords"):
        SamOnnx(params).load()
    with pytest.raises(ValueError, match="mask_source"):
        SamOnnxParams(mask_source="high_res")
