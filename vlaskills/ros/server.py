"""Running ``vlaskills_node``: init, autostart (configure + activate), spin, clean shutdown.

Ctrl-C and SIGTERM shut rclpy down (its signal handlers); the node then stops
its threads, closes its bag and frees its models before the process exits, so
no worker thread or shared-memory segment outlives it.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

__all__ = ["run_server"]

log = logging.getLogger("vlaskills.ros")


def run_server(
    node_name: str = "vlaskills_node",
    parameters: dict[str, Any] | None = None,
    ros_args: Sequence[str] = (),
    autostart: bool = True,
    threads: int = 0,
) -> int:
    """Run the node until shutdown; returns the process exit status (0, or 1 when the
    autostart transitions fail). ``parameters`` override any params file in ``ros_args``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from .node import VlaskillsNode

    rclpy.init(args=["vlaskills_node", *ros_args])
    overrides = [Parameter(name, value=value) for name, value in (parameters or {}).items()]
    node = VlaskillsNode(node_name, parameter_overrides=overrides)
    status = 0
    # threads for subscriptions, lifecycle and parameter services, plus one per active goal
    executor = MultiThreadedExecutor(num_threads=threads or 6 + node.max_active_goals)
    executor.add_node(node)
    try:
        if autostart:
            ok = TransitionCallbackReturn.SUCCESS
            if node.trigger_configure() != ok or node.trigger_activate() != ok:
                node.get_logger().error("autostart failed: the node stays inactive")
                status = 1
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.release()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return status
