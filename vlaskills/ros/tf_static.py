"""Static transforms from ``/tf_static``, chained between any two frames (tf2 is not on PyPI).

Each ``geometry_msgs/TransformStamped`` gives the pose of ``child_frame_id`` in
``header.frame_id`` (translation in metres, rotation quaternion xyzw), as tf2
defines it. The frames form a tree; a lookup composes the transforms along the
path through the two frames' nearest common ancestor. Later messages replace
earlier transforms of the same child (tf2's static semantics). Pure Python: the
messages may come from rclpy or rosbags.
"""

from __future__ import annotations

import threading
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..perception.geometry import rotation_to_quaternion
from ..perception.transforms import StaticTransform

__all__ = ["StaticTfBuffer", "compose", "from_matrix"]


def _name(frame: str) -> str:
    return str(frame).lstrip("/")


def from_matrix(parent: str, child: str, matrix: np.ndarray) -> StaticTransform:
    """A StaticTransform from a 4x4 matrix mapping child coordinates to parent ones."""
    t = matrix[:3, 3]
    return StaticTransform(
        parent,
        child,
        (float(t[0]), float(t[1]), float(t[2])),
        rotation_to_quaternion(matrix[:3, :3]),
    )


def compose(a: StaticTransform, b: StaticTransform) -> StaticTransform:
    """``a`` (child in parent) after ``b`` (grandchild in child): grandchild in parent."""
    if a.child != b.parent:
        raise ValueError(f"compose: expected b.parent == '{a.child}', got '{b.parent}'")
    return from_matrix(a.parent, b.child, a.matrix @ b.matrix)


class StaticTfBuffer:
    """A tree of static transforms; thread-safe (callbacks add, workers look up)."""

    def __init__(self) -> None:
        self._parent_of: dict[str, StaticTransform] = {}  # child → its pose in its parent
        self._lock = threading.Lock()

    def add(self, transforms: Iterable[Any]) -> int:
        """Add TransformStamped-like messages; returns how many were stored.

        A transform that would close a cycle, or whose rotation is not a unit
        quaternion, raises ValueError naming it.
        """
        stored = 0
        with self._lock:
            for msg in transforms:
                parent, child = _name(msg.header.frame_id), _name(msg.child_frame_id)
                if not parent or not child or parent == child:
                    raise ValueError(f"transform '{parent}' -> '{child}': expected two frames")
                t, r = msg.transform.translation, msg.transform.rotation
                q = np.array([r.x, r.y, r.z, r.w], dtype=float)
                norm = float(np.linalg.norm(q))
                if not np.isfinite(norm) or abs(norm - 1.0) > 1e-3:
                    raise ValueError(
                        f"transform '{parent}' -> '{child}': expected a unit quaternion, "
                        f"got norm {norm:.4f}"
                    )
                if child in self._ancestors(parent):
                    raise ValueError(f"transform '{parent}' -> '{child}' would close a cycle")
                q /= norm
                self._parent_of[child] = StaticTransform(
                    parent,
                    child,
                    (float(t.x), float(t.y), float(t.z)),
                    (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
                )
                stored += 1
        return stored

    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its ancestors, nearest first."""
        chain = [frame]
        while chain[-1] in self._parent_of:
            chain.append(self._parent_of[chain[-1]].parent)
        return chain

    def _to_ancestor(self, frame: str, ancestor: str) -> np.ndarray:
        """4x4 matrix mapping ``frame`` coordinates into ``ancestor`` coordinates."""
        matrix = np.eye(4)
        while frame != ancestor:
            step = self._parent_of[frame]
            matrix = step.matrix @ matrix
            frame = step.parent
        return matrix

    def lookup(self, parent: str, child: str) -> StaticTransform | None:
        """The pose of ``child`` in ``parent`` (maps child coordinates to parent ones),
        or None when the two frames are not connected."""
        parent, child = _name(parent), _name(child)
        with self._lock:
            up_child = self._ancestors(child)
            up_parent = self._ancestors(parent)
            common = next((f for f in up_child if f in up_parent), None)
            if common is None:
                return None
            matrix = np.linalg.inv(self._to_ancestor(parent, common)) @ self._to_ancestor(
                child, common
            )
        return from_matrix(parent, child, matrix)

    @property
    def frames(self) -> set[str]:
        with self._lock:
            return set(self._parent_of) | {t.parent for t in self._parent_of.values()}
