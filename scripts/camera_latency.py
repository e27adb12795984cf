"""Camera → callback latency of the node's colour subscription, two ways.

    .venv/bin/python scripts/camera_latency.py [--mode own|executor|helper] [--frames 300]

A sample camera (``vlaskills.ros.sample_camera``, Middlebury 640x480 rgb8 + 32FC1
depth + CameraInfo, stamped at publish) runs at 30 Hz in a child process; this
process configures a real ``VlaskillsNode`` (no models: only configure) and
measures, for each colour image, the time from its header stamp to the start of
``CameraInputs.on_color``:

- ``own`` (what the node does): the subscriptions on the lifecycle node itself,
  ``CameraInputs.subscribe(node)``: their own group, served by a thread of its own
  (:mod:`vlaskills.ros.camera_thread`);
- ``executor``: the same subscriptions in a plain MutuallyExclusiveCallbackGroup,
  served by the node's executor;
- ``helper``: the former design, the same callbacks on a helper node
  ``<name>_camera`` spun by a SingleThreadedExecutor on a thread of its own.

In every mode the node is spun by a MultiThreadedExecutor with as many threads as
``run_server`` uses.

DDS stays on the loopback (``vlaskills.ros.env.localhost_env``). Prints median and
p95 in milliseconds.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vlaskills.ros.env import localhost_env  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mode", choices=["own", "executor", "helper"], default="own")
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    localhost_env()
    import numpy as np
    import rclpy
    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
    from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
    from rclpy.node import Node

    from vlaskills.ros.inputs import sensor_qos
    from vlaskills.ros.node import VlaskillsNode

    rclpy.init()
    node = VlaskillsNode("latency_node")
    node.trigger_configure()
    inputs = node.inputs
    assert inputs is not None, "configure failed"
    camera = subprocess.Popen(
        [sys.executable, "-m", "vlaskills.ros.sample_camera", "--rate", "30"],
        cwd=ROOT,
        env=dict(os.environ),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    latencies: list[float] = []
    done = threading.Event()
    on_color = inputs.on_color

    def timed(msg: object) -> None:
        now = time.time_ns()
        stamp = msg.header.stamp  # type: ignore[attr-defined]
        latencies.append((now - (stamp.sec * 10**9 + stamp.nanosec)) / 1e6)
        on_color(msg)
        if len(latencies) >= args.frames:
            done.set()

    inputs.on_color = timed  # type: ignore[method-assign]
    executor = MultiThreadedExecutor(num_threads=6 + node.max_active_goals)
    executor.add_node(node)
    threads = [threading.Thread(target=executor.spin, daemon=True)]
    helper = None
    if args.mode == "own":
        inputs.subscribe(node)
    elif args.mode == "executor":
        inputs.subscribe(node, MutuallyExclusiveCallbackGroup())
    else:
        from sensor_msgs.msg import CameraInfo, Image

        s = inputs.settings
        helper = Node("latency_node_camera", start_parameter_services=False)
        qos = sensor_qos(s.qos_depth)
        helper.create_subscription(Image, s.color_topic, inputs.on_color, qos)
        helper.create_subscription(Image, s.depth_topic, inputs.on_depth, qos)
        helper.create_subscription(CameraInfo, s.camera_info_topic, inputs.on_info, qos)
        own = SingleThreadedExecutor()
        own.add_node(helper)
        threads.append(threading.Thread(target=own.spin, daemon=True))
    for t in threads:
        t.start()
    try:
        if not done.wait(60 + args.frames / 10):
            print(f"only {len(latencies)} frames arrived", file=sys.stderr)
    finally:
        camera.terminate()
        camera.wait(10)
        rclpy.try_shutdown()
    # the first frames include discovery and warm-up: drop them
    values = np.array(latencies[20:] or latencies)
    print(
        f"{args.mode}: {len(values)} frames, stamp -> on_color median "
        f"{np.median(values):.1f} ms, p95 {np.percentile(values, 95):.1f} ms"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
