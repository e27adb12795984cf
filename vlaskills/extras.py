"""Optional dependencies (the package's extras) and the error that names the missing one.

The core (skills, perception, plugins, the command line) installs and runs with
``pip install vlaskills``; a face or tool with heavier needs comes with an extra:

- ``[mcp]``: the MCP SDK, for ``vlaskills serve`` and :mod:`vlaskills.client`;
- ``[eval]``: matplotlib, for ``vlaskills eval --report`` plots;
- ``[ros]``: ROS 2 Jazzy from PyPI wheels, for ``vlaskills ros`` (see docs/ros.md).

Each is imported only where it is used, after :func:`require_extra`.
"""

from __future__ import annotations

import importlib.util

from .failures import BackendError

__all__ = ["require_extra"]


def require_extra(module: str, extra: str, purpose: str) -> None:
    """Raise a :class:`BackendError` naming ``pip install 'vlaskills[extra]'`` when
    ``module`` (an import name) is not installed; ``purpose`` says what needs it."""
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package missing, or a broken install
        found = False
    if not found:
        raise BackendError(
            f"{purpose} needs the optional dependency '{module}', which is not installed",
            hints=[f"run: pip install 'vlaskills[{extra}]'"],
        )
