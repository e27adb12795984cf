"""The node's skill server (the frame it holds is a :class:`vlaskills.types.Frame`).

The node's actions, its continuous mode and bag replay run skills through
:class:`vlaskills.serving.SkillServer` exactly as the CLI and the MCP server
do: one inference at a time, per-goal overrides, the camera → target transform
from the node's TF buffer at each image's stamp. Pure Python: tests drive it without rclpy.
"""

from __future__ import annotations

from ..config import Config
from ..runtime import Perception
from ..serving.server import SkillServer

__all__ = ["SkillRunner"]

_DERIVED_CACHE = 8  # goals' distinct override sets kept


class SkillRunner(SkillServer):
    """The node's skill server, built from the node's config (models load on activate)."""

    def __init__(self, config: Config, perception: Perception | None = None) -> None:
        super().__init__(perception or Perception(config), cache_size=_DERIVED_CACHE)
