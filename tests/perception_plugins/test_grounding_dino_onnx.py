"""grounding_dino_onnx: caption, sub-sentence masks, thresholds and phrases on a signature graph."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import PROBE_OFFSET, grounding_dino_graph
from vlaskills.backends import Role
from vlaskills.config import Config, RoleConfig
from vlaskills.failures import ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception_plugins import grounding_dino_onnx
from vlaskills.perception_plugins.grounding_dino_onnx import (
    GroundingDinoOnnx,
    GroundingDinoOnnxParams,
    resized_size,
)
from vlaskills.perception_plugins.grounding_text import (
    build_caption,
    generate_masks_with_special_tokens_and_transfer_map,
    load_bert_tokenizer,
    tokenize_caption,
)
from vlaskills.perception_plugins.onnx_session import RuntimeParams
from vlaskills.plugins import Registry
from vlaskills.runtime import Perception
from vlaskills.types import Frame

CPU = RuntimeParams(providers=("CPUExecutionProvider",), warmup_runs=0)
PROMPTS = ["cat", "remote control", "the running dog"]
# [CLS] cat . remote control . the running dog . [SEP]
#   0    1  2    3      4     5  6     7     8  9   10


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


@pytest.fixture(scope="module")
def tokenizer(model_store: ModelStore):
    return load_bert_tokenizer(model_store.require("all_minilm_l6_v2") / "vocab.txt")


def _blocks(n: int, blocks: list[tuple[int, int]]) -> np.ndarray:
    mask = np.zeros((n, n), bool)
    for a, b in blocks:
        mask[a : b + 1, a : b + 1] = True
    return mask


def test_caption_is_lower_case_phrases_joined_by_dots():
    caption, spans = build_caption(["Cat", " Remote  Control. ", "what?"])
    assert caption == "cat . remote control . what ."
    assert [caption[a:b] for a, b in spans] == ["cat", "remote control", "what"]
    with pytest.raises(ValueError, match="non-empty"):
        build_caption(["cat", " . "])


def test_masks_and_positions_as_the_original_export_example():
    # the export script's own example: "the running dog ." = [CLS] the running dog . [SEP]
    ids = np.array([[101, 1996, 2770, 3899, 1012, 102]])
    attention, positions, phrases = generate_masks_with_special_tokens_and_transfer_map(
        ids, [101, 102, 1012, 1029]
    )
    np.testing.assert_array_equal(positions, [[0, 0, 1, 2, 3, 0]])
    np.testing.assert_array_equal(attention[0], _blocks(6, [(0, 0), (1, 4), (5, 5)]))
    np.testing.assert_array_equal(phrases[0][0], [False, True, True, True, False, False])


def test_question_marks_also_cut_sub_sentences_and_rows_are_independent():
    ids = np.array([[101, 7, 1029, 8, 9, 1012, 102], [101, 7, 8, 1012, 9, 1012, 102]])
    attention, positions, phrases = generate_masks_with_special_tokens_and_transfer_map(
        ids, [101, 102, 1012, 1029]
    )
    np.testing.assert_array_equal(positions, [[0, 0, 1, 0, 1, 2, 0], [0, 0, 1, 2, 0, 1, 0]])
    np.testing.assert_array_equal(attention[0], _blocks(7, [(0, 0), (1, 2), (3, 5), (6, 6)]))
    np.testing.assert_array_equal(attention[1], _blocks(7, [(0, 0), (1, 3), (4, 5), (6, 6)]))
    assert [len(p) for p in phrases] == [2, 2]


def test_tokenised_caption_has_each_phrase_at_its_token_positions(tokenizer):
    tokens = tokenize_caption(tokenizer, PROMPTS)
    assert tokens.tokens[1] == "cat" and tokens.tokens[3:5] == ("remote", "control")
    assert tokens.spans == ((1,), (3, 4), (6, 7, 8))
    assert tokens.input_ids[0, [0, 2, 5, 9, 10]].tolist() == [101, 1012, 1012, 1012, 102]
    np.testing.assert_array_equal(tokens.position_ids, [[0, 0, 1, 0, 1, 2, 0, 1, 2, 3, 0]])
    expected = _blocks(11, [(0, 0), (1, 2), (3, 5), (6, 9), (10, 10)])
    np.testing.assert_array_equal(tokens.text_token_mask[0], expected)
    assert tokens.attention_mask.all() and not tokens.token_type_ids.any()
    assert tokens.input_ids.dtype == np.int64 and tokens.text_token_mask.dtype == np.bool_


def test_long_captions_are_cut_to_max_text_len(tokenizer):
    prompts = [f"object number {i}" for i in range(80)]  # 4 tokens each with its dot
    tokens = tokenize_caption(tokenizer, prompts, max_text_len=256)
    assert tokens.input_ids.shape == (1, 256) and tokens.text_token_mask.shape == (1, 256, 256)
    assert tokens.spans[0] == (1, 2, 3) and tokens.spans[-1] == ()  # cut off
    assert tokens.input_ids[0, -1] != 102  # the original slices [SEP] away too


@pytest.mark.parametrize(
    ("size", "expected"),
    [
        ((480, 640), (800, 1066)),
        ((640, 480), (1066, 800)),
        ((1080, 1920), (750, 1333)),  # longer side capped: shorter = round(1333 * 1080 / 1920)
        ((800, 1200), (800, 1200)),  # already at 800: unchanged
        ((100, 2000), (67, 1340)),  # the original's int() can overshoot max_size a little
    ],
)
def test_resize_rule_is_the_originals(size, expected):
    assert resized_size(*size) == expected


def _detector(path: Path, store: ModelStore, **kwargs) -> GroundingDinoOnnx:
    params = GroundingDinoOnnxParams(model_path=str(path), runtime=CPU, **kwargs)
    det = GroundingDinoOnnx(params, store)
    det.load()
    return det


@pytest.fixture(scope="module")
def graph(tmp_path_factory, tokenizer) -> Path:
    ids = {w: tokenizer.token_to_id(w) for w in ("cat", "remote", "control", "running", "dog")}
    boxes = np.tile(np.array([0.5, 0.5, 0.1, 0.1], np.float32), (900, 1))
    boxes[0], boxes[1], boxes[3] = (
        [0.5, 0.5, 0.2, 0.4],
        [0.25, 0.75, 0.1, 0.1],
        [0.95, 0.05, 0.2, 0.2],
    )
    targets = {
        0: (ids["cat"], _logit(0.9), -1, -8.0),
        1: (ids["remote"], _logit(0.6), ids["control"], _logit(0.3)),
        2: (ids["dog"], _logit(0.3), -1, -8.0),  # below box_threshold 0.35
        3: (ids["running"], _logit(0.5), ids["cat"], _logit(0.45)),  # dog phrase wins
        4: (1012, _logit(0.8), -1, -8.0),  # only a separator lights up: no phrase
    }
    return grounding_dino_graph(tmp_path_factory.mktemp("gdino") / "g.onnx", targets, boxes)


def test_every_text_input_reaches_the_model_in_its_slot(graph, model_store):
    det = _detector(graph, model_store)
    text = det.encode_text(PROMPTS)
    logits, boxes = det.forward(det.preprocess_image(np.zeros((48, 64, 3), np.uint8)), text)
    n = text.input_ids.shape[1]
    assert logits.shape == (900, 256) and boxes.shape == (900, 4)
    block_sizes = text.text_token_mask[0].sum(axis=1)
    np.testing.assert_allclose(
        logits[899, :n] + PROBE_OFFSET, text.position_ids[0] + 0.01 * block_sizes, atol=1e-5
    )
    np.testing.assert_allclose(logits[898, :n] + PROBE_OFFSET, 2.0)  # mask 1, token types 0
    assert np.isneginf(logits[:, n:]).all()


def test_thresholds_phrases_and_pixel_boxes(graph, model_store):
    det = _detector(graph, model_store)
    text = det.encode_text(PROMPTS)
    logits, boxes = det.forward(det.preprocess_image(np.zeros((480, 640, 3), np.uint8)), text)
    dets, found = det.decode_phrases(logits, boxes, text, 640, 480)
    assert dets.labels == ("cat", "remote control", "the running dog")
    np.testing.assert_allclose(dets.scores, [0.9, 0.6, 0.5], atol=1e-6)
    assert found.queries.tolist() == [0, 1, 3]
    assert found.phrases == ("cat", "remote control", "cat running")  # every token > 0.25
    np.testing.assert_allclose(
        dets.xyxy, [[256, 144, 384, 336], [128, 336, 192, 384], [544, 0, 640, 72]], atol=1e-3
    )


@pytest.mark.parametrize(
    ("box_threshold", "text_threshold", "labels", "phrases"),
    [
        (
            0.35,
            0.35,
            ("cat", "remote control", "the running dog"),
            ("cat", "remote", "cat running"),
        ),
        (0.35, 0.46, ("cat", "remote control", "the running dog"), ("cat", "remote", "running")),
        (
            0.25,
            0.25,
            ("cat", "remote control", "the running dog", "the running dog"),
            ("cat", "remote control", "cat running", "dog"),
        ),
        (0.55, 0.25, ("cat", "remote control"), ("cat", "remote control")),
        (0.95, 0.25, (), ()),
    ],
)
def test_box_and_text_thresholds_keep_their_original_meaning(
    graph, model_store, box_threshold, text_threshold, labels, phrases
):
    det = _detector(graph, model_store, box_threshold=box_threshold, text_threshold=text_threshold)
    text = det.encode_text(PROMPTS)
    logits, boxes = det.forward(det.preprocess_image(np.zeros((48, 64, 3), np.uint8)), text)
    dets, found = det.decode_phrases(logits, boxes, text, 64, 48)
    assert dets.labels == labels and found.phrases == phrases


def test_image_is_resized_and_imagenet_normalised(graph, model_store):
    det = _detector(graph, model_store)
    tensor = det.preprocess_image(np.full((480, 640, 3), 200, np.uint8))
    assert tensor.shape == (1, 3, 800, 1066) and tensor.dtype == np.float32
    expected = (200 / 255 - np.array([0.485, 0.456, 0.406])) / np.array([0.229, 0.224, 0.225])
    np.testing.assert_allclose(tensor[0].mean(axis=(1, 2)), expected, rtol=1e-5)
    assert np.ptp(tensor[0], axis=(1, 2)).max() < 1e-5


def test_fixed_size_exports_are_fed_their_size(tmp_path, model_store):
    path = grounding_dino_graph(
        tmp_path / "fixed.onnx", {}, np.zeros((900, 4)), image_name="image", image_size=(800, 1200)
    )
    det = _detector(path, model_store)
    assert det.preprocess_image(np.zeros((480, 640, 3), np.uint8)).shape == (1, 3, 800, 1200)
    assert len(det.detect(np.zeros((480, 640, 3), np.uint8), prompts=["cat"])) == 0


def test_detect_needs_prompts_and_files(graph, model_store, tmp_path):
    det = _detector(graph, model_store)
    with pytest.raises(ValueError, match="open-vocabulary"):
        det.detect(np.zeros((48, 64, 3), np.uint8))
    assert det.vocabulary is None
    missing = GroundingDinoOnnx(
        GroundingDinoOnnxParams(model_path=str(tmp_path / "x.onnx")), model_store
    )
    with pytest.raises(ModelMissingError, match=r"grounding_dino_onnx\.model_path"):
        missing.load()
    no_vocab = GroundingDinoOnnx(
        GroundingDinoOnnxParams(model_path=str(graph), tokenizer=str(tmp_path / "vocab.txt")),
        model_store,
    )
    with pytest.raises(ModelMissingError, match="tokenizer"):
        no_vocab.load()


def test_a_user_tokenizer_json_gives_the_same_tokens(tmp_path, tokenizer, model_store):
    tokenizer.save(str(tmp_path / "tokenizer.json"))
    own = load_bert_tokenizer(tmp_path / "tokenizer.json")
    a, b = tokenize_caption(own, PROMPTS), tokenize_caption(tokenizer, PROMPTS)
    np.testing.assert_array_equal(a.input_ids, b.input_ids)
    assert a.spans == b.spans


def test_find_object_runs_through_the_plugin_with_config_params(graph, model_store):
    registry = Registry.discover(entry_points=False)
    if (Role.DETECTOR, "grounding_dino_onnx") not in registry.backends:  # not yet a default
        registry = Registry.discover(entry_points=False, extra=[grounding_dino_onnx])
    section = {"model_path": str(graph), "runtime": {"providers": ["CPUExecutionProvider"]}}
    config = Config(
        detector=RoleConfig("grounding_dino_onnx", {"grounding_dino_onnx": section}),
        segmenter=RoleConfig("box"),
    )
    from vlaskills.skills.find_object import find_object

    result = find_object(
        Perception(config, registry, model_store),
        Frame(rgb=np.zeros((480, 640, 3), np.uint8)),
        "remote control",
    )
    assert not hasattr(result, "code"), result
    assert result.target.label == "remote control"
    np.testing.assert_allclose(result.target.bbox, [128, 336, 192, 384], atol=1e-3)
