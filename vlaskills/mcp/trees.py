"""The ``run_tree`` tool: behaviour trees from ``config/trees/*.yaml`` on one frame.

Offered only when :mod:`vlaskills.tree` provides ``run_tree`` and at least one
spec loads. Planners choose a tree by name (never by path); the result is the
tree's status, its blackboard outputs in the DESIGN.md JSON shapes and, on
FAILURE, the failing leaf's structured failure.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..config import default_config_path
from ..failures import ConfigError, SkillFailure
from ..jsonio import found_to_json, grasp_to_json, outcome_to_json
from ..runtime import Perception
from ..skills.propose_grasp import Grasp
from ..skills.results import FoundObject
from ..types import Frame

__all__ = ["TreeBook", "default_trees_dir"]

log = logging.getLogger(__name__)


def default_trees_dir() -> Path:
    return default_config_path().parent / "trees"


def _runner() -> Callable[..., Any] | None:
    try:
        module = importlib.import_module("vlaskills.tree")
    except ImportError as exc:  # the tree package is optional for this server
        log.info("no behaviour-tree runner: %s", exc)
        return None
    run = getattr(module, "run_tree", None)
    return run if callable(run) else None


class TreeBook:
    """The runnable trees by name, loaded once from a directory of YAML specs."""

    def __init__(self, directory: Path | None = None) -> None:
        self.run = _runner()
        self.specs: dict[str, Any] = {}
        self.problems: dict[str, str] = {}
        if self.run is None:
            return
        from ..tree import load_spec

        folder = directory or default_trees_dir()
        for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else []:
            try:
                spec = load_spec(path)
            except ConfigError as exc:  # a broken spec is reported, the others still served
                self.problems[path.name] = exc.message
                log.warning("tree spec %s: %s", path, exc.message)
                continue
            self.specs[spec.name] = spec

    @property
    def names(self) -> list[str] | None:
        """Tree names for the tool schema; None when there is nothing to run."""
        return list(self.specs) if self.run is not None and self.specs else None

    def execute(
        self, name: str, perception: Perception, frame: Frame, query: str, timeout_s: float
    ) -> tuple[SkillFailure | None, dict[str, Any]]:
        """Run tree ``name``; returns (failure or None, the JSON result)."""
        assert self.run is not None
        outcome = self.run(self.specs[name], perception, frame, query, timeout_s=timeout_s)
        outputs = dict(outcome.outputs)
        found = outputs.pop("find_result", None)  # its target is `target`: say it once
        if "localization" in outputs:
            outputs.pop("target", None)  # the localization holds the target
        result: dict[str, Any] = {
            "tree": outcome.tree,
            "status": outcome.status,
            "ticks": outcome.ticks,
            "outputs": {key: _value_to_json(v) for key, v in outputs.items()},
            "feedback": [{"node": n, "message": m} for n, m in outcome.feedback if m],
        }
        if found is not None:
            result["candidates"] = [c.evidence() for c in found.candidates]
        return outcome.failure, result


def _value_to_json(value: Any) -> Any:
    if isinstance(value, FoundObject):
        return found_to_json(value)
    if isinstance(value, Grasp):
        return grasp_to_json(value)
    return outcome_to_json(value)
