"""The ``run_tree`` tool: behaviour trees from ``config/trees/*.yaml`` on one frame.

Offered when at least one spec loads. Planners choose a tree by name (never by
path). The answer is the same envelope as ``vlaskills tree run --json``
(:func:`vlaskills.serving.tree_envelope`): the tree's outcome as ``result`` —
status, blackboard outputs in the DESIGN.md shapes, the behaviours' feedback,
the candidates seen — and, on FAILURE, the failing leaf's structured failure.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ..config import default_config_path
from ..failures import ConfigError, InputError
from ..io import check_text_file
from ..tree import TreeSpec, load_spec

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

    def spec(self, name: str) -> TreeSpec:
        """The spec of tree ``name`` (names come from the tool schema's enum)."""
        return self.specs[name]
