"""CLIP's byte-level BPE tokenizer, built with ``tokenizers`` from OpenAI's merges file.

Reproduces ``clip/simple_tokenizer.py`` and ``clip.tokenize``:

- text: HTML entities unescaped (twice), whitespace collapsed, stripped,
  lower-cased (the original also runs ``ftfy.fix_text``, which repairs
  mojibake and leaves ordinary text as it is; it is not applied here);
- words: the original's regex
  ``'s|'t|'re|'ve|'m|'ll|'d|[\\p{L}]+|[\\p{N}]|[^\\s\\p{L}\\p{N}]+``, each
  word's bytes mapped to printable characters (``bytes_to_unicode``), BPE
  with ``</w>`` marking a word's end;
- vocabulary: the 256 byte characters, the same with ``</w>``, the first
  48,894 merges, then ``<|startoftext|>`` (49406) and ``<|endoftext|>`` (49407);
- ``tokenize``: ``[49406] + ids + [49407]`` cut to the context length (the
  last kept token becomes ``<|endoftext|>``) and zero-padded.

The merges file is ``bpe_simple_vocab_16e6.txt.gz`` (model ``clip_bpe_vocab``).
"""

from __future__ import annotations

import gzip
import html
import re
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import ModelMissingError
from ..hints import Hint

__all__ = ["CONTEXT_LENGTH", "EOT", "SOT", "ClipTokenizer", "bytes_to_unicode"]

SOT, EOT = 49406, 49407
CONTEXT_LENGTH = 77
_WORDS = r"""'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+"""
_NUM_MERGES = 49152 - 256 - 2


@lru_cache(maxsize=1)
def bytes_to_unicode() -> dict[int, str]:
    """GPT-2/CLIP's reversible map from the 256 byte values to printable characters."""
    bs = [
        *range(ord("!"), ord("~") + 1),
        *range(ord("¡"), ord("¬") + 1),
        *range(ord("®"), ord("ÿ") + 1),
    ]
    cs = bs[:]
    n = 0
    for b in range(256):
        if b not in bs:
            bs.append(b)
            cs.append(256 + n)
            n += 1
    return dict(zip(bs, (chr(c) for c in cs), strict=True))


def clean_text(text: str) -> str:
    text = html.unescape(html.unescape(text)).strip()
    return re.sub(r"\s+", " ", text).strip().lower()


class ClipTokenizer:
    """Text → CLIP token ids. ``path`` is the gzipped merges file."""

    def __init__(self, path: Path) -> None:
        if not path.is_file():
            raise ModelMissingError(
                f"CLIP BPE merges file {path} does not exist",
                hints=[
                    Hint.fix_setup(
                        "vlaskills models pull clip_bpe_vocab",
                        "pull the CLIP vocabulary",
                    ),
                ],
            )
        self._tokenizer = _build(path)

    def encode(self, text: str) -> list[int]:
        """Token ids of ``text`` without the start/end tokens."""
        ids: list[int] = self._tokenizer.encode(clean_text(text)).ids
        return ids

    def tokenize(self, texts: Sequence[str], context_length: int = CONTEXT_LENGTH) -> np.ndarray:
        """(N, context_length) int64, as ``clip.tokenize(texts, truncate=True)``."""
        out = np.zeros((len(texts), context_length), dtype=np.int64)
        for row, text in enumerate(texts):
            ids = [SOT, *self.encode(text), EOT][:context_length]
            ids[-1] = EOT
            out[row, : len(ids)] = ids
        return out


def _build(path: Path) -> Any:
    from tokenizers import Regex, Tokenizer, models, pre_tokenizers

    with gzip.open(path) as handle:
        lines = handle.read().decode("utf-8").split("\n")[1 : _NUM_MERGES + 1]
    merges = [tuple(line.split()) for line in lines]
    chars = list(bytes_to_unicode().values())
    vocab = [*chars, *(c + "</w>" for c in chars), *("".join(m) for m in merges)]
    vocab += ["<|startoftext|>", "<|endoftext|>"]
    bpe = models.BPE(
        vocab={token: i for i, token in enumerate(vocab)},
        merges=[(a, b) for a, b in merges],
        end_of_word_suffix="</w>",
        fuse_unk=False,
    )
    tokenizer = Tokenizer(bpe)
    tokenizer.pre_tokenizer = pre_tokenizers.Sequence(
        [
            pre_tokenizers.Split(Regex(_WORDS), behavior="removed", invert=True),
            pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
        ]
    )
    return tokenizer
