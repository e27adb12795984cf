"""onnxruntime sessions with execution-provider preference and a logged fallback."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..failures import BackendError

__all__ = ["create_session"]

log = logging.getLogger(__name__)


def create_session(path: Path, providers: Sequence[str], threads: int = 0) -> Any:
    """An InferenceSession over the first available of ``providers`` (preference order).

    Providers this onnxruntime build lacks are skipped with a log line saying
    so; CPU is always appended last so a robot without a GPU still runs.
    ``threads`` = 0 lets onnxruntime choose.
    """
    import onnxruntime as ort  # heavy: imported on load, never at plugin import

    available = set(ort.get_available_providers())
    chosen = [p for p in providers if p in available]
    for missing in (p for p in providers if p not in available):
        log.info("%s: provider %s is not available in this onnxruntime", path.name, missing)
    if "CPUExecutionProvider" not in chosen:
        chosen.append("CPUExecutionProvider")
    options = ort.SessionOptions()
    options.log_severity_level = 3  # warnings from graph optimisers are noise to users
    if threads > 0:
        options.intra_op_num_threads = threads
    try:
        session = ort.InferenceSession(str(path), sess_options=options, providers=chosen)
    except Exception as exc:  # onnxruntime raises its own unrelated exception types
        raise BackendError(f"onnxruntime cannot load {path}: {exc}") from exc
    log.info("%s: running on %s", path.name, ", ".join(session.get_providers()))
    return session
