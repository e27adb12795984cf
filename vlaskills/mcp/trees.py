"""The ``run_tree`` tool: behaviour trees from ``config/trees/*.yaml`` on one frame.

Offered when at least one spec loads. Planners choose a tree by name (never by
path). The result is the same JSON as ``vlaskills tree run --json``: the tree's
status, its blackboard outputs in the DESIGN.md shapes and, on FAILURE, the
failing leaf's structured failure.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from ..config import default_config_path
from ..failures import ConfigError, InputError, SkillFailure
from ..io import check_text_file
from ..jsonio import tree_outcome_to_json
from ..runtime import Perception
from ..tree import TreeSpec, load_spec, run_tree
from ..types import Frame

__all__ = ["TreeBook", "default_trees_dir"]

log = logging.getLogger(__name__)


def default_trees_dir() -> Path:
    return default_config_path().parent / "trees"


class TreeBook:
    """The runnable trees by name, loaded once from a directory of YAML specs."""

    def __init__(self, directory: Path | None = None) -> None:
        self.specs: dict[str, TreeSpec] = {}
        self.problems: dict[str, str] = {}
        folder = directory or default_trees_dir()
        for path in sorted(folder.glob("*.yaml")) if folder.is_dir() else []:
            try:
                check_text_file(path, "tree spec")  # binary or deeply nested YAML
                spec = load_spec(path)
            except (ConfigError, InputError) as exc:  # reported; the other specs still served
                self.problems[path.name] = exc.message
                log.warning("tree spec %s: %s", path, exc.message)
                continue
            self.specs[spec.name] = spec

    @property
    def names(self) -> list[str] | None:
        """Tree names for the tool schema; None when there is nothing to run."""
        return list(self.specs) or None

    def execute(
        self, name: str, perception: Perception, frame: Frame, query: str, timeout_s: float
    ) -> tuple[SkillFailure | None, dict[str, Any]]:
        """Run tree ``name``; returns (failure or None, the JSON result)."""
        outcome = run_tree(self.specs[name], perception, frame, query, timeout_s=timeout_s)
        return outcome.failure, tree_outcome_to_json(outcome)
