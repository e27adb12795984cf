"""A callback group of a node served by a thread of its own (the camera's hot path).

rclpy's executors take whole nodes, so a node's subscriptions all share the
node's executor: with the skill server's MultiThreadedExecutor every colour
image waited for a wait set of every service, action and timer of the node to
be rebuilt and for a pool thread to take it. Here the camera subscriptions stay
on the node (its namespace, remaps and graph entry apply) but their group is
served only by a :class:`GroupThread`: a single-threaded executor that waits on
that group's entities alone (:meth:`Executor.wait_for_ready_callbacks` with
``nodes=[node]`` and :meth:`Executor.can_execute` narrowed to the group), while
the group itself refuses to be executed from any other thread, so the node's
own executor leaves it alone whatever kind it is.

Measured by ``scripts/camera_latency.py`` (640x480 rgb8 at 30 Hz, stamp → callback):
see :meth:`vlaskills.ros.inputs.CameraInputs.subscribe`.
"""

from __future__ import annotations

import threading
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import (
    ExternalShutdownException,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
)

__all__ = ["GroupThread", "OwnThreadGroup"]

_POLL_S = 0.5  # the wait's timeout: how soon new entities of the group are waited on


class OwnThreadGroup(MutuallyExclusiveCallbackGroup):
    """Mutually exclusive, and executable only from the thread that serves it."""

    def __init__(self) -> None:
        super().__init__()
        self.thread_id: int | None = None  # the serving thread's ident, once started

    def can_execute(self, entity: Any) -> bool:
        return threading.get_ident() == self.thread_id and super().can_execute(entity)


class _GroupExecutor(SingleThreadedExecutor):
    """Waits on one callback group's entities only."""

    def __init__(self, group: OwnThreadGroup, context: Any) -> None:
        super().__init__(context=context)
        self._group = group

    def can_execute(self, entity: Any) -> bool:
        return entity.callback_group is self._group and super().can_execute(entity)


class GroupThread:
    """Serve ``group``'s callbacks on ``node`` from a daemon thread named ``name``."""

    def __init__(self, node: Any, group: OwnThreadGroup, name: str) -> None:
        self._node = node
        self._group = group
        self._executor = _GroupExecutor(group, node.context)
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._started = threading.Event()

    def start(self) -> None:
        self._thread.start()
        self._started.wait(5.0)

    def _run(self) -> None:
        self._group.thread_id = threading.get_ident()
        self._started.set()
        nodes = [self._node]
        while True:
            try:
                handler, _, _ = self._executor.wait_for_ready_callbacks(_POLL_S, nodes)
            except TimeoutException:
                continue
            except (ShutdownException, ExternalShutdownException):
                return  # stop() or the context shut down (Ctrl-C)
            handler()
            error = handler.exception()
            if error is not None:
                raise error

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the thread (a callback in progress finishes first)."""
        self._executor.shutdown(timeout_sec=timeout)
        self._thread.join(timeout)
        self._group.thread_id = None
