"""Running ``vlaskills_node``: init, autostart (configure + activate), spin, clean shutdown.

Ctrl-C (SIGINT) and SIGTERM are handled here, not by rclpy's own handlers: rclpy's
shut the context down from inside the signal handler, while the continuous-mode
worker and the camera thread were still running, and the worker's next publish
failed ("publisher's context is invalid"). Here a signal only asks for a stop; the
main thread then stops the node's activity (running goals cancelled, the
continuous worker and the camera thread joined, models freed) while the context
is still valid, stops the executor, destroys the node and only then shuts rclpy
down — so no thread publishes on a dead context, no traceback is printed, and no
worker thread or shared-memory segment outlives the process (exit status 0). When the
autostart transitions fail the process exits at once with the failure's exit status.
"""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["run_server"]

log = logging.getLogger("vlaskills.ros")

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run_server(
    node_name: str = "vlaskills_node",
    parameters: dict[str, Any] | None = None,
    ros_args: Sequence[str] = (),
    autostart: bool = True,
    threads: int = 0,
    foreground: Callable[[Any, threading.Event], None] | None = None,
) -> int:
    """Run the node until SIGINT/SIGTERM; returns the process exit status: 0 after a
    signal, or at once when the autostart transitions fail, the failure's status
    (:func:`vlaskills.serving.exit_status`: 2 a bad config key, 1 a missing model).
    ``ros_args``: rcl's arguments (``--ros-args -r __ns:=/robot1 ...``,
    :mod:`vlaskills.ros.rosargs`); ones rcl cannot parse raise InputError (INVALID_INPUT,
    exit status 2) before any node exists. ``parameters`` override any params file or
    ``-p`` in ``ros_args``. ``foreground(node, stop)``,
    when given, runs on the main thread once the node spins (e.g. an MCP server over the
    node's cameras, :mod:`vlaskills.live`); the node stops when it returns or ``stop`` is
    set (a signal), whichever comes first."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    from ..failures import FailureCode, SkillFailure
    from ..serving.status import exit_status
    from .node import VlaskillsNode
    from .rosargs import ros_args_error

    stop = threading.Event()
    previous = {}
    on_main = threading.current_thread() is threading.main_thread()
    if on_main:  # signal handlers can only be installed from the main thread

        def request_stop(signum: int, frame: Any) -> None:
            stop.set()  # a second Ctrl-C while stopping changes nothing

        previous = {sig: signal.signal(sig, request_stop) for sig in _SIGNALS}
    try:
        rclpy.init(
            args=["vlaskills_node", *ros_args],
            signal_handler_options=SignalHandlerOptions.NO if on_main else None,
        )
    except Exception as exc:  # rcl refused the ROS arguments: a usage error, no node yet
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        usage = ros_args_error(exc)
        if usage is None:
            raise
        raise usage from None
    node = None
    executor = None
    status = 0
    try:
        overrides = [Parameter(name, value=value) for name, value in (parameters or {}).items()]
        node = VlaskillsNode(node_name, parameter_overrides=overrides)
        node.get_logger().debug(
            f"{node.get_fully_qualified_name()}: ROS arguments {' '.join(ros_args) or '(none)'}"
        )
        # threads for subscriptions, lifecycle and parameter services, plus one per goal
        executor = MultiThreadedExecutor(num_threads=threads or 6 + node.max_active_goals)
        executor.add_node(node)
        if autostart and not stop.is_set():
            ok = TransitionCallbackReturn.SUCCESS
            if node.trigger_configure() != ok or node.trigger_activate() != ok:
                failure = node.failure or SkillFailure(
                    FailureCode.BACKEND_ERROR, "a lifecycle transition failed"
                )
                status = exit_status(failure)
                node.get_logger().error(
                    f"autostart failed ({failure.code.value}): exiting with status {status}"
                )
                stop.set()  # the same status as `vlaskills find` for the same failure

        def spin() -> None:
            try:
                executor.spin()
            except ExternalShutdownException:
                pass
            finally:
                stop.set()  # the executor ended on its own (context shut down elsewhere)

        spinner = threading.Thread(target=spin, name="vlaskills-executor", daemon=True)
        spinner.start()
        if foreground is not None and not stop.is_set():
            try:
                foreground(node, stop)
            finally:
                stop.set()
        while not stop.wait(0.2):  # an Event wait with a timeout lets signal handlers run
            pass
        # stop everything that publishes while the context is still valid; goals are
        # cancelled and answer before the executor stops
        node.stop_activity()
        executor.shutdown(timeout_sec=10.0)
        spinner.join(10.0)
    except KeyboardInterrupt:  # a signal before our handlers were installed
        pass
    finally:
        if node is not None:
            node.release()
            if executor is not None:
                executor.shutdown(timeout_sec=5.0)
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status
