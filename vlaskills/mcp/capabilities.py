"""What this perception server can do, for a planner deciding what to ask.

``capabilities`` (a tool and the resource ``vlaskills://capabilities``)
answers: which backend plays each role (and which others could, via
``set: ["<role>.backend=NAME"]``), whether the detector's vocabulary is open
or closed (with its labels), typical latency on this machine, and the models
in use with their licences. Latency comes from the calls this server has
served; until there are some, one warm-up run of find_object on a real
640x480 photo measures it (lazily, on the first capabilities request, or at
startup with ``--warmup``).
"""

from __future__ import annotations

import os
import platform
import threading
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..backends import Role
from ..failures import FailureCode, VlaskillsError
from ..runtime import Perception
from .sources import FrameSource

__all__ = ["LatencyBook", "capabilities", "describe_perception", "warm_up"]

_WINDOW = 50  # calls per tool kept for the running median


class LatencyBook:
    """Wall-clock milliseconds of served calls per tool (thread-safe, last 50 kept)."""

    def __init__(self) -> None:
        self._ms: dict[str, deque[float]] = {}
        self._source: dict[str, str] = {}
        self._lock = threading.Lock()

    def record(self, tool: str, ms: float, source: str = "served calls") -> None:
        with self._lock:
            if self._source.get(tool) != source and source == "served calls":
                self._ms.pop(tool, None)  # real calls replace the warm-up estimate
            self._ms.setdefault(tool, deque(maxlen=_WINDOW)).append(ms)
            self._source[tool] = source

    def has(self, tool: str) -> bool:
        with self._lock:
            return bool(self._ms.get(tool))

    def summary(self) -> dict[str, dict[str, Any]]:
        with self._lock:
            return {
                tool: {
                    "median_ms": round(float(np.median(samples)), 1),
                    "p95_ms": round(float(np.percentile(samples, 95)), 1),
                    "samples": len(samples),
                    "source": self._source[tool],
                }
                for tool, samples in sorted(self._ms.items())
            }


def warm_up(perception: Perception, book: LatencyBook, runs: int = 3) -> None:
    """Load and warm every backend (:meth:`Perception.warm_up`: one forward pass each,
    the text matcher's encoder included), then time find_object on the sample photo
    (first run: cold, excluded) without the per-frame cache (repeats on one photo
    would measure cache hits)."""
    from ..samples import sample_photo
    from ..skills.find_object import find_object

    start = time.perf_counter()
    spent = perception.warm_up()
    book.record(
        "warm_up", (time.perf_counter() - start) * 1000, "load + one pass: " + ", ".join(spent)
    )
    perception = perception.uncached()
    photo, _ = sample_photo()
    start = time.perf_counter()
    find_object(perception, photo, "cup")
    book.record("cold_start", (time.perf_counter() - start) * 1000, "warm-up on a 640x480 photo")
    for _ in range(runs):
        start = time.perf_counter()
        find_object(perception, photo, "cup")
        book.record("find_object", (time.perf_counter() - start) * 1000, "warm-up, 640x480 photo")


def _vocabulary(perception: Perception) -> dict[str, Any]:
    try:
        labels = perception.detector.vocabulary
    except VlaskillsError as exc:
        return {"open": None, "labels": None, "error": exc.message}
    if labels is None:
        return {"open": True, "labels": None, "note": "free-text prompts"}
    return {"open": False, "labels": list(labels)}


def _models(perception: Perception) -> list[dict[str, Any]]:
    used: dict[str, str] = {}
    for role, backend in perception.backends_in_use():
        info = perception.registry.get(role, backend)
        for model in info.models:
            used.setdefault(model, f"{role.value}:{info.name}")
    rows = []
    for name, backend in used.items():
        spec = perception.models.specs.get(name)
        status = perception.models.status(name).value if spec else "unknown"
        rows.append(
            {
                "name": name,
                "used_by": backend,
                "license": spec.license if spec else "unknown",
                "status": status,
            }
        )
    return rows


def describe_perception(perception: Perception) -> dict[str, Any]:
    """The static part: backends per role, vocabulary, models and licences (computed once)."""
    backends = {}
    for role in Role:
        selected = perception.config.role(role.value).backend
        info = perception.registry.get(role, selected)
        backends[role.value] = {
            "selected": selected,
            "description": info.description,
            "package": f"{info.package} {info.version}".strip(),
            "available": [b.name for b in perception.registry.by_role(role)],
        }
    return {
        "backends": backends,
        "vocabulary": _vocabulary(perception),
        "models": _models(perception),
        "thresholds": {
            "detection.score_threshold": perception.config.detection.score_threshold,
            "detection.evidence_threshold": perception.config.detection.evidence_threshold,
            "verification.min_margin": perception.config.verification.min_margin,
        },
        "failure_codes": [code.value for code in FailureCode],
    }


def capabilities(
    static: Mapping[str, Any],
    cameras: Mapping[str, FrameSource],
    trees: list[str] | None,
    book: LatencyBook,
    files: str = "none",
) -> dict[str, Any]:
    """The whole capabilities object: ``static`` plus frame sources, trees and latency.

    ``files``: which ``image`` paths a call may name — "image_root" (relative paths under
    the server's root; the root itself is not disclosed), "any" (``--allow-any-path``) or
    "none" (cameras only).
    """
    return {
        **static,
        "frame_sources": {
            "files": files != "none",
            "file_access": files,
            "cameras": [source.describe() for source in cameras.values()],
        },
        "trees": trees or [],
        "latency": book.summary(),
        "machine": _machine(),
    }


def _machine() -> dict[str, Any]:
    return {"cpus": os.cpu_count(), "platform": platform.platform(terse=True)}
