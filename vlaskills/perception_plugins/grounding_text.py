"""Grounding DINO's text side: caption, BERT tokens, sub-sentence masks, phrase assignment.

This follows the original repository (``groundingdino/util/inference.py``,
``models/GroundingDINO/bertwarper.py``, ``util/utils.py``):

- the caption is the prompts, lower-cased, joined as ``"a . b . c ."``;
- it is tokenised by BERT's uncased WordPiece tokenizer: ``[CLS] a . b . c . [SEP]``;
- ``generate_masks_with_special_tokens_and_transfer_map``: the special tokens
  ``[CLS] [SEP] . ?`` cut the caption into sub-sentences; tokens attend only
  within their own sub-sentence (a block-diagonal self-attention mask, with
  ``[CLS]``/``[SEP]`` attending to themselves), and position ids restart at 0 in
  each sub-sentence (the closing ``.`` included);
- sequences longer than ``max_text_len`` (256) are cut to it;
- a query is kept when its highest token probability (sigmoid of the logit)
  exceeds ``box_threshold``; its phrase is the tokens whose probability
  exceeds ``text_threshold`` (``get_phrases_from_posmap``).

Labels are the prompts themselves: each kept query goes to the prompt whose
tokens score highest among the prompts that have a token above
``text_threshold`` (queries with none are dropped, as they would get an empty
phrase), and its score is that prompt's best token probability.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import ModelMissingError
from ..hints import Hint

__all__ = [
    "SPECIAL_TOKENS",
    "CaptionTokens",
    "GroundedPhrases",
    "assign_phrases",
    "build_caption",
    "generate_masks_with_special_tokens_and_transfer_map",
    "load_bert_tokenizer",
    "tokenize_caption",
]

SPECIAL_TOKENS = ("[CLS]", "[SEP]", ".", "?")  # the sub-sentence separators of the original
MAX_TEXT_LEN = 256


def clean_prompt(prompt: str) -> str:
    """Lower-case, single spaces, no ``.``/``?`` (they would split the phrase in two)."""
    text = re.sub(r"[.?]", " ", prompt.lower())
    return " ".join(text.split())


def build_caption(prompts: Sequence[str]) -> tuple[str, tuple[tuple[int, int], ...]]:
    """``["cat", "remote control"]`` → ``("cat . remote control .", ((0, 3), (6, 20)))``.

    The spans are each prompt's character range in the caption.
    """
    cleaned = [clean_prompt(p) for p in prompts]
    if not cleaned or any(not c for c in cleaned):
        raise ValueError(f"prompts: expected non-empty phrases, got {list(prompts)!r}")
    spans, parts, at = [], [], 0
    for text in cleaned:
        spans.append((at, at + len(text)))
        parts.append(text)
        at += len(text) + len(" . ")
    return " . ".join(parts) + " .", tuple(spans)


def load_bert_tokenizer(path: Path) -> Any:
    """A ``tokenizers`` BERT uncased tokenizer from a vocab.txt or a tokenizer.json."""
    if not path.is_file():
        raise ModelMissingError(
            f"BERT tokenizer file {path} does not exist",
            hints=[
                Hint.fix_setup(
                    "vlaskills models pull all_minilm_l6_v2",
                    "pull all_minilm_l6_v2 (its vocab.txt is BERT's), "
                    "or set detector.grounding_dino_onnx.tokenizer to a tokenizer.json",
                )
            ],
        )
    from tokenizers import BertWordPieceTokenizer, Tokenizer

    if path.suffix == ".json":
        tokenizer = Tokenizer.from_file(str(path))
    else:
        tokenizer = BertWordPieceTokenizer(str(path), lowercase=True)
    tokenizer.no_padding()
    tokenizer.no_truncation()
    return tokenizer


def generate_masks_with_special_tokens_and_transfer_map(
    input_ids: np.ndarray, special_ids: Sequence[int]
) -> tuple[np.ndarray, np.ndarray, list[list[np.ndarray]]]:
    """(bs, T) int ids → ((bs, T, T) bool attention, (bs, T) int64 positions, phrase masks).

    A line-for-line port of the original: for every special token at column
    ``col`` (row-major order), the tokens after the previous special token up
    to ``col`` inclusive form a block; the first and last columns attend to
    themselves only. The third result lists, per row, a (T,) bool mask of the
    tokens of each phrase (the separator excluded).
    """
    bs, num_token = input_ids.shape
    special = np.isin(input_ids, np.asarray(special_ids))
    attention = np.tile(np.eye(num_token, dtype=bool)[None], (bs, 1, 1))
    position_ids = np.zeros((bs, num_token), dtype=np.int64)
    phrases: list[list[np.ndarray]] = [[] for _ in range(bs)]
    previous_col = 0
    for row, col in np.argwhere(special):
        if col == 0 or col == num_token - 1:
            attention[row, col, col] = True
            position_ids[row, col] = 0
        else:
            attention[row, previous_col + 1 : col + 1, previous_col + 1 : col + 1] = True
            position_ids[row, previous_col + 1 : col + 1] = np.arange(col - previous_col)
            phrase = np.zeros(num_token, dtype=bool)
            phrase[previous_col + 1 : col] = True
            phrases[row].append(phrase)
        previous_col = col
    return attention, position_ids, phrases


@dataclass(frozen=True, eq=False)
class CaptionTokens:
    """The six text inputs of the export, plus where each prompt's tokens are.

    Arrays have a batch axis of 1; ``T`` ≤ ``max_text_len``. ``spans[k]`` are
    the token indices of ``prompts[k]`` (empty when truncation cut it off).
    """

    prompts: tuple[str, ...]
    caption: str
    input_ids: np.ndarray  # (1, T) int64
    attention_mask: np.ndarray  # (1, T) bool
    token_type_ids: np.ndarray  # (1, T) int64
    position_ids: np.ndarray  # (1, T) int64
    text_token_mask: np.ndarray  # (1, T, T) bool
    spans: tuple[tuple[int, ...], ...]
    tokens: tuple[str, ...]  # the WordPiece strings, for phrases and debugging

    def feeds(self) -> dict[str, np.ndarray]:
        return {
            "input_ids": self.input_ids,
            "attention_mask": self.attention_mask,
            "position_ids": self.position_ids,
            "token_type_ids": self.token_type_ids,
            "text_token_mask": self.text_token_mask,
        }


def tokenize_caption(
    tokenizer: Any, prompts: Sequence[str], max_text_len: int = MAX_TEXT_LEN
) -> CaptionTokens:
    caption, char_spans = build_caption(prompts)
    encoding = tokenizer.encode(caption)
    ids = np.asarray(encoding.ids, dtype=np.int64)[None]
    special_ids = [tokenizer.token_to_id(t) for t in SPECIAL_TOKENS]
    attention, positions, _ = generate_masks_with_special_tokens_and_transfer_map(
        ids, [i for i in special_ids if i is not None]
    )
    n = min(ids.shape[1], max_text_len)  # the original slices everything to max_text_len
    is_special = np.asarray(encoding.special_tokens_mask, dtype=bool)
    spans = tuple(
        tuple(
            i
            for i, (a, b) in enumerate(encoding.offsets[:n])
            if not is_special[i] and start <= a and b <= end and b > a
        )
        for start, end in char_spans
    )
    return CaptionTokens(
        prompts=tuple(prompts),
        caption=caption,
        input_ids=ids[:, :n],
        attention_mask=np.asarray(encoding.attention_mask, dtype=bool)[None, :n],
        token_type_ids=np.asarray(encoding.type_ids, dtype=np.int64)[None, :n],
        position_ids=positions[:, :n],
        text_token_mask=attention[:, :n, :n],
        spans=spans,
        tokens=tuple(encoding.tokens[:n]),
    )


@dataclass(frozen=True, eq=False)
class GroundedPhrases:
    """Kept queries: index, prompt index, score, and the original's phrase text."""

    queries: np.ndarray  # (K,) int64 query indices
    prompt_ids: np.ndarray  # (K,) int64 into CaptionTokens.prompts
    scores: np.ndarray  # (K,) float32 best token probability of the assigned prompt
    phrases: tuple[str, ...]  # tokens above text_threshold, WordPieces joined


def _phrase_text(tokens: Sequence[str]) -> str:
    words: list[str] = []
    for token in tokens:
        if token.startswith("##") and words:
            words[-1] += token[2:]
        elif token != ".":  # the original strips "." from phrases
            words.append(token)
    return " ".join(words)


def assign_phrases(
    logits: np.ndarray,
    tokens: CaptionTokens,
    box_threshold: float,
    text_threshold: float,
) -> GroundedPhrases:
    """(Q, L) raw token logits of one image → the kept queries and their prompts."""
    n = tokens.input_ids.shape[1]
    with np.errstate(over="ignore"):
        probs = 1.0 / (1.0 + np.exp(-np.asarray(logits, dtype=np.float32)[:, :n]))
    keep = np.flatnonzero(probs.max(axis=1) > box_threshold)
    posmap = probs[keep] > text_threshold
    posmap[:, :1] = False  # get_phrases_from_posmap(left_idx=0): never [CLS]
    posmap[:, MAX_TEXT_LEN - 1 :] = False  # ... and right_idx=255
    per_prompt = np.full((len(keep), len(tokens.spans)), -np.inf, dtype=np.float32)
    for k, span in enumerate(tokens.spans):
        if span:
            idx = np.asarray(span)
            hit = posmap[:, idx].any(axis=1)
            per_prompt[hit, k] = probs[keep][hit][:, idx].max(axis=1)
    assigned = per_prompt.argmax(axis=1) if len(tokens.spans) else np.zeros(len(keep), np.int64)
    valid = np.isfinite(per_prompt[np.arange(len(keep)), assigned]) if len(keep) else keep > 0
    rows = np.flatnonzero(valid)
    phrases = tuple(
        _phrase_text([tokens.tokens[i] for i in np.flatnonzero(posmap[r])]) for r in rows
    )
    return GroundedPhrases(
        queries=keep[rows].astype(np.int64),
        prompt_ids=assigned[rows].astype(np.int64),
        scores=per_prompt[rows, assigned[rows]].astype(np.float32),
        phrases=phrases,
    )
