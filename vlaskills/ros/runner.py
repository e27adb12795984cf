"""The node's skill server (the frame it holds is a :class:`vlaskills.types.Frame`).

The node's actions, its continuous mode and bag replay run skills through
:class:`vlaskills.serving.SkillServer` exactly as the CLI and the MCP server
do: one inference at a time, per-goal overrides, the camera → target transform
from the node's TF buffer at each image's stamp. Pure Python: tests drive it without rclpy.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..config import Config
from ..failures import FailureCode, SkillFailure
from ..hints import Hint
from ..runtime import Perception
from ..serving.server import SkillServer

__all__ = ["SkillRunner", "node_inactive"]

_DERIVED_CACHE = 8  # goals' distinct override sets kept


def node_inactive(node_name: str, evidence: Mapping[str, Any] | None = None) -> SkillFailure:
    """BACKEND_UNAVAILABLE: the answer to a goal or call while the lifecycle node
    ``node_name`` (its fully qualified name) is not active, with the command that
    activates it (in the hint's text too: a ROS result carries only the text)."""
    command = f"ros2 lifecycle set {node_name} activate"
    return SkillFailure(
        FailureCode.BACKEND_UNAVAILABLE,
        f"the ROS node {node_name} is not active",
        {"state": "inactive", **(evidence or {})},
        (Hint.fix_setup(command, f"activate it: {command}"),),
    )


class SkillRunner(SkillServer):
    """The node's skill server, built from the node's config (models load on activate)."""

    def __init__(self, config: Config, perception: Perception | None = None) -> None:
        super().__init__(perception or Perception(config), cache_size=_DERIVED_CACHE)
