"""clip_onnx: CLIP BPE tokens, crop transform and contrastive softmax on signature graphs."""

from __future__ import annotations

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import clip_text_graph, clip_vision_graph
from vlaskills.backends import Verifier
from vlaskills.failures import ModelMissingError
from vlaskills.models import ModelStore
from vlaskills.perception_plugins.clip_onnx import (
    CLIP_MEAN,
    CLIP_STD,
    ClipOnnx,
    ClipOnnxParams,
    clip_preprocess,
    crop_box,
)
from vlaskills.perception_plugins.clip_tokenizer import EOT, SOT, ClipTokenizer
from vlaskills.perception_plugins.onnx_session import RuntimeParams
from vlaskills.types import Frame

CPU = RuntimeParams(providers=("CPUExecutionProvider",), warmup_runs=0)

# Token ids from OpenAI's own clip/simple_tokenizer.py (clip-anytorch 2.6.0, with ftfy and
# regex installed) on the same merges file: SimpleTokenizer().encode(text)
REFERENCE = {
    "a photo of a cat": [320, 1125, 539, 320, 2368],
    "a red mug": [320, 736, 9722],
    "A Photo of a RED   coffee-mug!!": [320, 1125, 539, 320, 736, 2453, 268, 9722, 748],
    "the robot's gripper isn't open": [518, 8797, 568, 2169, 2440, 2923, 713, 1488],
    "naïve café 3.14 ±": [1097, 35689, 563, 15304, 274, 269, 272, 275, 126, 365],
    "emoji 🤖 robot": [16327, 46146, 8797],
    "hello&amp;world": [3306, 261, 1002],
    "supercalifragilisticexpialidocious": [1642, 2857, 13093, 2076, 5868, 26850, 835, 639, 38466],
    "a photo of a cardboard box on the shelf.": [
        320,
        1125,
        539,
        320,
        19845,
        2063,
        525,
        518,
        10955,
        269,
    ],
    "ÆØÅ déjà vu": [42495, 17483, 127, 354, 25466, 73, 21259, 13230],
    "1234567": [272, 273, 274, 275, 276, 277, 278],
    "#hashtag @user": [258, 9238, 287, 7031],
}


@pytest.fixture(scope="module")
def tokenizer(model_store: ModelStore) -> ClipTokenizer:
    return ClipTokenizer(model_store.require("clip_bpe_vocab") / "bpe_simple_vocab_16e6.txt.gz")


@pytest.mark.parametrize(("text", "ids"), list(REFERENCE.items()))
def test_bpe_matches_openai_simple_tokenizer(tokenizer, text, ids):
    assert tokenizer.encode(text) == ids


def test_tokenize_adds_start_end_pads_and_truncates(tokenizer):
    ids = tokenizer.tokenize(["a photo of a cat", "cat " * 100])
    assert ids.shape == (2, 77) and ids.dtype == np.int64
    assert ids[0, :7].tolist() == [SOT, 320, 1125, 539, 320, 2368, EOT] and not ids[0, 7:].any()
    assert ids[1, 0] == SOT and ids[1, -1] == EOT and (ids[1, 1:-1] == 2368).all()


def test_clip_transform_resizes_shorter_side_and_centre_crops():
    rgb = np.zeros((300, 200, 3), np.uint8)  # → 224 x 336 (int(224 * 300 / 200)), crop at 56
    rgb[:100] = (255, 0, 0)  # red rows end at 112 after resizing: 56 rows survive the crop
    out = clip_preprocess(rgb)
    assert out.shape == (3, 224, 224) and out.dtype == np.float32
    red = (np.array([1.0, 0.0, 0.0]) - CLIP_MEAN) / CLIP_STD
    black = -CLIP_MEAN / CLIP_STD
    np.testing.assert_allclose(out[:, 20, 100], red, rtol=1e-5)
    np.testing.assert_allclose(out[:, 80, 100], black, rtol=1e-5)
    assert abs(np.argmin(out[0, :, 100] > 0) - 56) <= 2  # the red/black edge


def test_crops_widen_clip_and_mask_the_background():
    frame = Frame(rgb=np.full((100, 200, 3), 255, np.uint8))
    assert crop_box(frame, np.array([10, 10, 50, 50]), None, 0.1, False).shape == (48, 48, 3)
    assert crop_box(frame, np.array([-20, 90, 260, 130]), None, 0.0, False).shape == (10, 200, 3)
    mask = np.zeros((100, 200), bool)
    mask[10:50, 10:30] = True
    crop = crop_box(frame, np.array([10, 10, 50, 50]), mask, 0.0, True)
    assert (crop[:, :20] == 255).all()
    assert (crop[:, 20:] == np.round(CLIP_MEAN * 255).astype(np.uint8)).all()


@pytest.fixture(scope="module")
def colours(tokenizer) -> list[int]:
    return [tokenizer.encode(w)[0] for w in ("red", "green", "blue")]


def _clip(tmp_path, store, colours, hf=True, attention_mask=False, **kwargs) -> ClipOnnx:
    vision = clip_vision_graph(tmp_path / "vision.onnx", hf=hf)
    text = clip_text_graph(tmp_path / "text.onnx", colours, hf=hf, attention_mask=attention_mask)
    params = ClipOnnxParams(vision_path=str(vision), text_path=str(text), runtime=CPU, **kwargs)
    clip = ClipOnnx(params, store)
    clip.load()
    return clip


def _halves() -> Frame:
    rgb = np.zeros((240, 320, 3), np.uint8)
    rgb[:, :160], rgb[:, 160:] = (255, 0, 0), (0, 0, 255)
    return Frame(rgb=rgb)


PROMPTS = ["a red thing", "a green thing", "a blue thing"]


def _expected(pixel: tuple[int, int, int], scale: float) -> np.ndarray:
    """softmax(scale * cos) of a uniform crop's normalised mean against the 3 colour axes."""
    image = (np.array(pixel) / 255 - CLIP_MEAN) / CLIP_STD
    texts = np.eye(3) + 1e-3  # the text graph counts each colour word (+ 1e-3)
    cos = (texts / np.linalg.norm(texts, axis=1, keepdims=True)) @ (image / np.linalg.norm(image))
    e = np.exp(scale * (cos - cos.max()))
    return e / e.sum()


@pytest.mark.parametrize("hf", [True, False])
def test_contrastive_probabilities_rank_the_right_colour(tmp_path, model_store, colours, hf):
    clip = _clip(tmp_path, model_store, colours, hf=hf, logit_scale=2.0, crop_margin=0.0)
    assert isinstance(clip, Verifier)
    boxes = np.array([[10, 10, 150, 230], [170, 10, 310, 230]], np.float32)
    probs = clip.score_many(_halves(), boxes, None, PROMPTS)
    np.testing.assert_allclose(probs[0], _expected((255, 0, 0), 2.0), rtol=1e-4)
    np.testing.assert_allclose(probs[1], _expected((0, 0, 255), 2.0), rtol=1e-4)
    assert probs.argmax(axis=1).tolist() == [0, 2]
    single = clip.score(_halves(), boxes[1], None, PROMPTS)
    np.testing.assert_allclose(single, probs[1], rtol=1e-6)
    sharp = _clip(tmp_path, model_store, colours, hf=hf, crop_margin=0.0)  # logit scale 100
    assert sharp.score(_halves(), boxes[0], None, PROMPTS)[0] > 0.999


def test_crops_and_texts_are_batched_and_texts_cached(tmp_path, model_store, colours):
    clip = _clip(tmp_path, model_store, colours)
    boxes = np.array([[10, 10, 150, 230], [170, 10, 310, 230], [0, 0, 320, 240]], np.float32)
    clip.score_many(_halves(), boxes, None, PROMPTS)
    assert (clip.vision_runs, clip.text_runs) == (1, 1)
    clip.score_many(_halves(), boxes, None, [*PROMPTS, "a purple thing"])
    assert (clip.vision_runs, clip.text_runs) == (2, 2)  # only the new prompt is encoded
    static = _clip(tmp_path / "..", model_store, colours, hf=False)  # batch axis fixed to 1
    static.score_many(_halves(), boxes, None, PROMPTS)
    assert (static.vision_runs, static.text_runs) == (3, 3)


def test_attention_mask_covers_the_tokens_up_to_end_of_text(tmp_path, model_store, tokenizer):
    # the graph counts "red", id 0 (the padding id) and "blue": with the mask ending at
    # <|endoftext|> the ~70 padding zeros are not counted ("!" alone is id 256, "!</w>")
    words = [tokenizer.encode("red")[0], 0, tokenizer.encode("blue")[0]]
    clip = _clip(
        tmp_path, model_store, words, attention_mask=True, logit_scale=2.0, crop_margin=0.0
    )
    probs = clip.score(_halves(), np.array([10, 10, 150, 230]), None, ["a red thing", "a !"])
    image = (np.array([1.0, 0, 0]) - CLIP_MEAN) / CLIP_STD
    texts = np.array([[1, 0, 0], [0, 0, 0]]) + 1e-3
    cos = (texts / np.linalg.norm(texts, axis=1, keepdims=True)) @ (image / np.linalg.norm(image))
    np.testing.assert_allclose(probs, np.exp(2 * cos) / np.exp(2 * cos).sum(), rtol=1e-4)


def test_prompt_template_and_errors(tmp_path, model_store, colours):
    clip = _clip(tmp_path, model_store, colours, prompt_template="a photo of something {}")
    probs = clip.score(_halves(), np.array([170, 10, 310, 230]), None, ["red", "blue"])
    assert probs.argmax() == 1 and probs.sum() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="at least one"):
        clip.score(_halves(), np.array([0, 0, 10, 10]), None, [])
    with pytest.raises(ValueError, match="placeholder"):
        ClipOnnxParams(prompt_template="a photo")
    with pytest.raises(ModelMissingError, match=r"verifier\.clip_onnx\.vision_path"):
        ClipOnnx(ClipOnnxParams(), model_store).load()
    with pytest.raises(ModelMissingError, match="clip_bpe_vocab") as info:
        ClipOnnx(ClipOnnxParams(), ModelStore(tmp_path)).load()
    assert info.value.hints[0].args == {"command": "vlaskills models pull clip_bpe_vocab"}
