"""Time-indexed transforms between frames: the small part of tf2 a moving camera needs.

tf2 is not on PyPI, so this is its core, in numpy, with no ROS in it (the ROS
face feeds it /tf and /tf_static messages, :mod:`vlaskills.ros.tf`):

- an *edge* is the pose of a ``child`` frame in its ``parent`` (translation in
  metres, rotation a unit quaternion xyzw: it maps child coordinates to parent
  ones), as a ``TransformStamped`` gives it. Each frame has at most one parent, so
  the frames form a forest; an edge that would close a cycle is refused;
- a *static* edge (``/tf_static``) holds at every stamp; a later one replaces it;
- a *dynamic* edge (``/tf``) keeps its samples of the last ``history_s`` seconds
  (counted back from its newest stamp, as tf2's cache time), sorted by stamp;
- :meth:`TfBuffer.lookup` chains the edges from ``source`` up to the two frames'
  nearest common ancestor and down to ``target``, each at the same stamp: between
  two samples, translation is interpolated linearly and rotation by slerp;
- extrapolation is refused: a stamp older than an edge's oldest sample, or newer
  than its newest one, by more than ``tolerance_s`` raises
  :class:`TransformUnavailable` (code TF_UNAVAILABLE) naming the frames, the stamp
  and the stamps available. Within the tolerance the nearest sample is held.

Stamps are integer nanoseconds (``Frame.stamp_ns``). Thread-safe: subscription
callbacks add while skill threads look up; a lookup may wait (``timeout``) for a
sample newer than the image, since /tf often trails the camera by a few ms.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..failures import FailureCode, SkillFailure, VlaskillsError
from ..hints import Hint
from ..types import Pose6D
from .geometry import quaternion_to_rotation, rotation_to_quaternion
from .transforms import StaticTransform

__all__ = [
    "TfBuffer",
    "TransformSource",
    "TransformUnavailable",
    "compose",
    "from_matrix",
    "interpolate",
    "slerp",
]

QUATERNION_TOLERANCE = 1e-3  # |q| this close to 1 is a rotation (rounded in a message)


def _name(frame: str) -> str:
    return str(frame).lstrip("/")  # tf2 frame ids carry no leading slash


def _seconds(stamp_ns: int | None) -> str:
    return "latest" if stamp_ns is None else f"{stamp_ns / 1e9:.3f} s"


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


def slerp(
    q0: Sequence[float] | np.ndarray, q1: Sequence[float] | np.ndarray, fraction: float
) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions xyzw, the shorter way round."""
    a, b = np.asarray(q0, float), np.asarray(q1, float)
    dot = float(a @ b)
    if dot < 0.0:  # q and -q are one rotation: take the short arc
        b, dot = -b, -dot
    if dot > 0.9995:  # nearly equal: lerp is exact to ~1e-7 and avoids 0/0
        out = a + fraction * (b - a)
    else:
        theta = math.acos(min(dot, 1.0))
        out = (math.sin((1 - fraction) * theta) * a + math.sin(fraction * theta) * b) / math.sin(
            theta
        )
    return np.asarray(out / np.linalg.norm(out))


@dataclass(frozen=True, eq=False)
class _Sample:
    stamp_ns: int
    translation: np.ndarray  # (3,) metres
    rotation: np.ndarray  # (4,) unit quaternion xyzw


def interpolate(a: _Sample, b: _Sample, stamp_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """(translation, rotation) at ``stamp_ns`` between samples ``a`` and ``b`` (a before b)."""
    span = b.stamp_ns - a.stamp_ns
    f = 0.0 if span <= 0 else min(max((stamp_ns - a.stamp_ns) / span, 0.0), 1.0)
    return a.translation + f * (b.translation - a.translation), slerp(a.rotation, b.rotation, f)


class TransformUnavailable(VlaskillsError):
    """No transform between two frames at a stamp: unknown or unconnected frames, or
    a stamp outside what the buffer holds (extrapolation is refused)."""

    code = FailureCode.TF_UNAVAILABLE

    def __init__(
        self,
        message: str,
        hints: Sequence[Hint | str] = (),
        *,
        target: str,
        source: str,
        stamp_ns: int | None,
        reason: str,
        edge: tuple[str, str] | None = None,
        available_ns: tuple[int, int] | None = None,
    ) -> None:
        super().__init__(message, hints)
        self.target, self.source, self.stamp_ns = target, source, stamp_ns
        self.reason = reason  # "unknown_frame" | "not_connected" | "too_old" | "too_new"
        self.edge = edge  # (parent, child) of the edge that failed
        self.available_ns = available_ns  # that edge's (oldest, newest) stamps

    def to_failure(self, evidence: Mapping[str, Any] | None = None) -> SkillFailure:
        found: dict[str, Any] = {
            "target_frame": self.target,
            "source_frame": self.source,
            "stamp_ns": self.stamp_ns,
            "reason": self.reason,
        }
        if self.edge is not None:
            found["edge"] = {"parent": self.edge[0], "child": self.edge[1]}
        if self.available_ns is not None:
            found["available_ns"] = list(self.available_ns)
        return super().to_failure({**found, **(evidence or {})})


class TransformSource(Protocol):
    """What a runtime looks camera transforms up in (:class:`TfBuffer` is one)."""

    def lookup(
        self, target: str, source: str, stamp_ns: int | None = None, timeout: float = 0.0
    ) -> StaticTransform: ...


class _Edge:
    """One child's pose in its parent: static, or a stamped history."""

    def __init__(self, parent: str, static: bool) -> None:
        self.parent = parent
        self.static = static
        self.samples: list[_Sample] = []  # sorted by stamp; one when static
        self.stamps: list[int] = []  # the samples' stamps (bisected on every add and lookup)

    def add(self, sample: _Sample, history_ns: int) -> None:
        if self.static:
            self.samples, self.stamps = [sample], [sample.stamp_ns]
            return
        i = bisect.bisect_left(self.stamps, sample.stamp_ns)
        if i < len(self.stamps) and self.stamps[i] == sample.stamp_ns:
            self.samples[i] = sample  # the same stamp again: the newer message wins
        else:
            self.samples.insert(i, sample)
            self.stamps.insert(i, sample.stamp_ns)
        self.prune(history_ns)

    def prune(self, history_ns: int) -> None:
        """Drop samples older than the newest minus the history (the newest stays)."""
        if self.static or not self.samples:
            return
        keep = min(
            bisect.bisect_left(self.stamps, self.stamps[-1] - history_ns), len(self.stamps) - 1
        )
        if keep > 0:
            del self.samples[:keep], self.stamps[:keep]

    @property
    def span(self) -> tuple[int, int]:
        return self.stamps[0], self.stamps[-1]


class TfBuffer:
    """Transforms per edge, static and time-indexed; chained lookups at one stamp."""

    def __init__(self, history_s: float = 10.0, tolerance_s: float = 0.0) -> None:
        self.history_s = history_s
        self.tolerance_s = tolerance_s
        self._edges: dict[str, _Edge] = {}  # child → its edge to its parent
        self._changed = threading.Condition()

    # --- settings ----------------------------------------------------------------------
    @property
    def history_s(self) -> float:
        return self._history_ns / 1e9

    @history_s.setter
    def history_s(self, value: float) -> None:
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"history_s: expected positive seconds, got {value}")
        self._history_ns = int(value * 1e9)

    @property
    def tolerance_s(self) -> float:
        return self._tolerance_ns / 1e9

    @tolerance_s.setter
    def tolerance_s(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"tolerance_s: expected seconds >= 0, got {value}")
        self._tolerance_ns = int(value * 1e9)

    # --- adding ------------------------------------------------------------------------
    def set_transform(
        self,
        parent: str,
        child: str,
        translation: Sequence[float],
        rotation: Sequence[float],
        stamp_ns: int = 0,
        static: bool = False,
    ) -> None:
        """Store the pose of ``child`` in ``parent`` at ``stamp_ns`` (static: at all stamps).

        ValueError (naming the edge) for a missing or equal frame name, a rotation that
        is not a unit quaternion, a non-finite translation, or an edge that would close
        a cycle. A child given a new parent (or switching between static and dynamic)
        forgets its former edge, as tf2 does.
        """
        parent, child = _name(parent), _name(child)
        if not parent or not child or parent == child:
            raise ValueError(f"transform '{parent}' -> '{child}': expected two frames")
        t = np.asarray(translation, float).reshape(3)
        q = np.asarray(rotation, float).reshape(4)
        norm = float(np.linalg.norm(q))
        if not np.all(np.isfinite(t)):
            raise ValueError(f"transform '{parent}' -> '{child}': translation is not finite")
        if not np.isfinite(norm) or abs(norm - 1.0) > QUATERNION_TOLERANCE:
            raise ValueError(
                f"transform '{parent}' -> '{child}': expected a unit quaternion, "
                f"got norm {norm:.4f}"
            )
        sample = _Sample(int(stamp_ns), t, q / norm)
        with self._changed:
            if child in self._ancestors(parent):
                raise ValueError(f"transform '{parent}' -> '{child}' would close a cycle")
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                edge = self._edges[child] = _Edge(parent, static)
            edge.add(sample, self._history_ns)
            self._changed.notify_all()

    # --- looking up --------------------------------------------------------------------
    def lookup(
        self, target: str, source: str, stamp_ns: int | None = None, timeout: float = 0.0
    ) -> StaticTransform:
        """The pose of ``source`` in ``target`` at ``stamp_ns`` (None: the latest stamp
        every dynamic edge on the path has), mapping ``source`` coordinates to ``target``
        ones (tf2's ``lookup_transform(target, source, time)``).

        Raises TransformUnavailable. When the stamp is newer than the data, or the
        frames are not connected yet, waits up to ``timeout`` seconds for more.
        """
        target, source = _name(target), _name(source)
        deadline = time.monotonic() + max(timeout, 0.0)
        with self._changed:
            while True:
                try:
                    matrix = self._lookup(target, source, stamp_ns)
                    break
                except TransformUnavailable as exc:
                    left = deadline - time.monotonic()
                    if exc.reason == "too_old" or left <= 0:
                        raise
                    self._changed.wait(left)
        return from_matrix(target, source, matrix)

    def can_transform(self, target: str, source: str, stamp_ns: int | None = None) -> bool:
        try:
            self.lookup(target, source, stamp_ns)
        except TransformUnavailable:
            return False
        return True

    def transform_pose(
        self, pose: Pose6D, target: str, stamp_ns: int | None = None, timeout: float = 0.0
    ) -> Pose6D:
        """``pose`` (in ``pose.frame_id``) expressed in ``target`` at ``stamp_ns``."""
        return self.lookup(target, pose.frame_id, stamp_ns, timeout).pose(pose)

    def transform_point(
        self,
        point: Sequence[float] | np.ndarray,
        source: str,
        target: str,
        stamp_ns: int | None = None,
        timeout: float = 0.0,
    ) -> np.ndarray:
        """(3,) ``point`` (metres, in ``source``) in ``target`` at ``stamp_ns``."""
        return self.lookup(target, source, stamp_ns, timeout).point(np.asarray(point, float))

    @property
    def frames(self) -> set[str]:
        with self._changed:
            return set(self._edges) | {e.parent for e in self._edges.values()}

    def status(self) -> list[dict[str, Any]]:
        """JSON-ready edges: parent, child, static, samples, oldest/newest stamps (ns)."""
        with self._changed:
            out = []
            for child, edge in sorted(self._edges.items()):
                oldest, newest = edge.span
                row: dict[str, Any] = {"parent": edge.parent, "child": child}
                row["static"] = edge.static
                if not edge.static:
                    row.update(samples=len(edge.samples), oldest_ns=oldest, newest_ns=newest)
                out.append(row)
            return out

    # --- internals (lock held) ------------------------------------------------------------
    def _ancestors(self, frame: str) -> list[str]:
        """``frame`` and its ancestors, nearest first."""
        chain = [frame]
        while chain[-1] in self._edges:
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _lookup(self, target: str, source: str, stamp_ns: int | None) -> np.ndarray:
        def unavailable(message: str, reason: str, hints: tuple[Hint, ...], **more: Any) -> Any:
            return TransformUnavailable(
                message, hints, target=target, source=source, stamp_ns=stamp_ns, reason=reason,
                **more,
            )  # fmt: skip

        known = set(self._edges) | {e.parent for e in self._edges.values()}
        for frame in (source, target):
            if frame not in known and source != target:
                raise unavailable(
                    f"no transform from '{source}' to '{target}': frame '{frame}' is not on "
                    f"/tf or /tf_static (known: {', '.join(sorted(known)) or 'none'})",
                    "unknown_frame",
                    (
                        Hint.fix_setup(
                            "",
                            f"publish the transforms that connect '{frame}' to the robot "
                            "(robot_state_publisher, a static_transform_publisher)",
                        ),
                    ),
                )
        up_source, up_target = self._ancestors(source), self._ancestors(target)
        common = next((f for f in up_source if f in up_target), None)
        if common is None:
            raise unavailable(
                f"no transform from '{source}' to '{target}': they are in separate trees "
                f"(roots '{up_source[-1]}' and '{up_target[-1]}')",
                "not_connected",
                (
                    Hint.fix_setup(
                        "",
                        f"publish a transform that joins '{up_source[-1]}' and "
                        f"'{up_target[-1]}' on /tf or /tf_static",
                    ),
                ),
            )
        path = up_source[: up_source.index(common)] + up_target[: up_target.index(common)]
        at = stamp_ns
        if at is None:  # tf2's time 0: the newest stamp all dynamic edges share
            newest = [self._edges[f].span[1] for f in path if not self._edges[f].static]
            at = min(newest) if newest else 0
        to_common_from_source = self._to_ancestor(source, common, at, unavailable)
        to_common_from_target = self._to_ancestor(target, common, at, unavailable)
        return np.asarray(np.linalg.inv(to_common_from_target) @ to_common_from_source)

    def _to_ancestor(self, frame: str, ancestor: str, stamp_ns: int, unavailable: Any) -> Any:
        """4x4 matrix mapping ``frame`` coordinates into ``ancestor`` ones at ``stamp_ns``."""
        matrix = np.eye(4)
        while frame != ancestor:
            edge = self._edges[frame]
            t, q = self._edge_at(edge, frame, stamp_ns, unavailable)
            step = np.eye(4)
            step[:3, :3] = quaternion_to_rotation(q)
            step[:3, 3] = t
            matrix = step @ matrix
            frame = edge.parent
        return matrix

    def _edge_at(
        self, edge: _Edge, child: str, stamp_ns: int, unavailable: Any
    ) -> tuple[np.ndarray, np.ndarray]:
        samples = edge.samples
        if edge.static:
            return samples[0].translation, samples[0].rotation
        oldest, newest = edge.span
        tol = self._tolerance_ns
        name = f"'{child}' in '{edge.parent}'"
        known = f"{_seconds(oldest)} .. {_seconds(newest)}"
        if stamp_ns < oldest - tol:
            raise unavailable(
                f"no transform {name} at {_seconds(stamp_ns)}: older than the transform "
                f"history ({known}; {self.history_s:g} s kept)",
                "too_old",
                (
                    Hint.fix_input(
                        "use a newer image: this one is older than the transforms kept "
                        "(frames.tf_history)",
                        "frame",
                    ),
                ),
                edge=(edge.parent, child),
                available_ns=(oldest, newest),
            )
        if stamp_ns > newest + tol:
            raise unavailable(
                f"no transform {name} at {_seconds(stamp_ns)}: newer than the latest one "
                f"({known}); extrapolation is refused",
                "too_new",
                (
                    Hint.fix_setup(
                        "",
                        f"check that {name} is published on /tf at the camera's rate and "
                        "clock, or wait longer for it (frames.tf_wait)",
                    ),
                ),
                edge=(edge.parent, child),
                available_ns=(oldest, newest),
            )
        i = bisect.bisect_left(edge.stamps, stamp_ns)
        if i == 0:
            return samples[0].translation, samples[0].rotation
        if i == len(samples):
            return samples[-1].translation, samples[-1].rotation
        return interpolate(samples[i - 1], samples[i], stamp_ns)
