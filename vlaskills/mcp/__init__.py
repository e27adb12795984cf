"""The MCP face of vlaskills: every skill as a tool for LLM planners (``vlaskills serve``).

Modules, outside in:

- :mod:`.cli` — ``vlaskills serve`` options and handler (``python -m vlaskills.mcp``);
- :mod:`.server` — the official SDK's low-level server: tools, resource, cancellation;
- :mod:`.http` — streamable HTTP with a bearer token (required beyond loopback);
- :mod:`.service` — one call: arguments → frame → :class:`vlaskills.serving.SkillServer`
  → the envelope (no MCP types);
- :mod:`.tools` — tool schemas generated from the skills' args dataclasses;
- :mod:`.sources` — frames from files (confined to an image root) or a camera: a
  replayed directory or ROS 2 bag (:mod:`vlaskills.sources`), or any
  :class:`FrameSource` (the ROS node's latest frame);
- :mod:`.capabilities` — backends, vocabulary, latency, licences;
- :mod:`.trees` — ``run_tree`` over ``config/trees/*.yaml``;

The planner side is :mod:`vlaskills.client`; wiring an agent: ``docs/mcp.md``.
Importing this package does not import the MCP SDK.
"""

from .sources import DirectoryCamera, FrameSource, frame_from_arguments

__all__ = ["DirectoryCamera", "FrameSource", "frame_from_arguments"]
