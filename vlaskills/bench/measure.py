"""Timing helpers of ``vlaskills bench``: medians and p95 over repeated runs, staged runs."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..timing import RunContext

__all__ = ["forward_all", "measure", "measure_staged", "members_of", "summarize"]


def summarize(samples: Sequence[float]) -> dict[str, float]:
    return {
        "median_ms": round(float(np.median(samples)), 3),
        "p95_ms": round(float(np.percentile(samples, 95)), 3),
        "runs": len(samples),
    }


def measure(fn: Callable[[], Any], repeat: int, warmup: int = 2) -> dict[str, float]:
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - start) * 1000)
    return summarize(samples)


def measure_staged(
    fn: Callable[[RunContext], Any], repeat: int, warmup: int = 2
) -> tuple[dict[str, float], dict[str, list[float]], list[float], Any]:
    """Like :func:`_measure` for ``fn(timings)``: (summary, each stage's samples, the
    wall-clock samples, the last return value). A stage absent from a run counts 0."""
    for _ in range(warmup):
        fn(RunContext())
    samples: list[float] = []
    runs: list[dict[str, float]] = []
    value = None
    for _ in range(repeat):
        timings = RunContext()
        start = time.perf_counter()
        value = fn(timings)
        samples.append((time.perf_counter() - start) * 1000)
        runs.append(dict(timings.timings.ms))
    names = dict.fromkeys(name for run in runs for name in run)
    stages = {name: [run.get(name, 0.0) for run in runs] for name in names}
    return summarize(samples), stages, samples, value


def members_of(detector: Any, name: str) -> list[tuple[str, Any]]:
    """The staged (preprocess → forward → decode) models behind ``detector``: its fusion
    members, or the detector itself; empty when it has no bare forward pass."""
    members = getattr(detector, "members", None)
    if members:
        return [(n, m) for n, m in members if hasattr(m, "forward")]
    return [(name, detector)] if hasattr(detector, "forward") else []


def forward_all(members: Sequence[tuple[str, Any]], rgb: np.ndarray) -> Callable[[], None]:
    """Every member's bare forward pass on its own preprocessed tensor of ``rgb``."""
    tensors = [(m, m.preprocess(rgb)) for _, m in members]

    def run() -> None:
        for member, tensor in tensors:
            member.forward(tensor)

    return run
