"""Signature-faithful ONNX graphs for the tests (built by the package) and signature-only files.

The builders live in :mod:`vlaskills.testing.signature_graphs` so
that ``vlaskills bench`` can time the backends on them too; see its docstring
for what each graph computes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vlaskills.testing.signature_graphs import (
    MAX_TEXT,
    PROBE_OFFSET,
    QUERIES,
    Dim,
    Graph,
    clip_text_graph,
    clip_vision_graph,
    grounding_dino_graph,
    sam_decoder_graph,
    sam_encoder_graph,
    yolo_graph,
)

__all__ = [
    "MAX_TEXT",
    "PROBE_OFFSET",
    "QUERIES",
    "clip_text_graph",
    "clip_vision_graph",
    "grounding_dino_graph",
    "sam_decoder_graph",
    "sam_encoder_graph",
    "signature_only",
    "yolo_graph",
]


# -- signatures only (for `models check`) -------------------------------------------------


def signature_only(
    path: Path,
    inputs: Sequence[tuple[str, str, Sequence[Dim]]],
    outputs: Sequence[tuple[str, str, Sequence[Dim]]],
) -> Path:
    """A valid ONNX file that declares ``inputs`` and ``outputs``; outputs are constants."""
    g = Graph()
    for name, dtype, dims in outputs:
        concrete = [d if isinstance(d, int) else 1 for d in dims]
        np_type = {
            "float32": np.float32,
            "float16": np.float16,
            "int64": np.int64,
            "int32": np.int32,
            "bool": np.bool_,
        }[dtype]
        g.op("Identity", g.const(np.zeros(concrete, np_type), np_type), out=name)
    return g.save(path, inputs, outputs)
