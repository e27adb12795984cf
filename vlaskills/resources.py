"""Where the repository's data folders (config/, interfaces/) are, however vlaskills is installed.

A checkout or ``pip install -e .`` has them beside the package; a colcon workspace
(packaging/ros/vlaskills) installs the package into ``<prefix>/lib/pythonX.Y/site-packages``
and the folders into ``<prefix>/share/vlaskills``, where ROS tools look for them.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["data_dir"]

_PACKAGE = Path(__file__).resolve().parent


def data_dir(name: str) -> Path:
    """The folder ``name`` (e.g. ``"config"``): the repository's where it exists, else the
    colcon install's ``share/vlaskills/<name>``, else the repository's (missing) path."""
    beside = _PACKAGE.parent / name
    if beside.is_dir():
        return beside
    # <prefix>/lib/pythonX.Y/site-packages/vlaskills -> <prefix>/share/vlaskills/<name>
    installed = _PACKAGE.parents[3] / "share" / "vlaskills" / name
    return installed if installed.is_dir() else beside
