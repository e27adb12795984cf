"""The node on loopback: Image publish → Detection2DArray receipt latency and sustained rate.

:func:`ros_latency_bench` starts ``vlaskills_node`` in a child process (continuous
mode, no target query: the default CPU detector on every frame, no rate bound
below the camera's), publishes the Middlebury RGB-D frame as a 640x480 camera
(rgb8 + 32FC1 depth + CameraInfo) at ``rate_hz`` from this process, and times
each Detection2DArray against the stamp of the image it answers (both clocks
are this machine's). DDS stays on the loopback (:mod:`vlaskills.ros.env`). Needs
the ``[ros]`` extra and the built interfaces (``make setup``).

Target: median latency ≤ the node's own detector time + 10 ms (``overhead_ms``:
the median latency minus the node's median inference time in the same run), and
no backlog (latency does not grow over the run; the node skips frames rather than
queue them). ``detector_ms`` is the detector timed alone in this process first.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .ros_node import BenchClient, NodeProcess, camera_params, loopback_env

__all__ = ["format_ros_report", "ros_latency_bench"]

TARGET_OVERHEAD_MS = 10.0
BENCH_NODE = "vlaskills_bench_node"


def _percentiles(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"median": None, "p95": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {
        "median": round(float(np.median(a)), 2),
        "p95": round(float(np.percentile(a, 95)), 2),
        "max": round(float(a.max()), 2),
    }


def _detector_ms(
    config_file: str | None, overrides: Sequence[str], frame: Any, runs: int = 20
) -> float:
    """The detector alone, in this process, before the node starts (no contention)."""
    from ..config import load_config
    from ..runtime import Perception

    detector = Perception(load_config(config_file, overrides)).detector
    detector.load()
    for _ in range(3):
        detector.detect(frame.rgb)
    samples = []
    for _ in range(runs):
        start = time.perf_counter()
        detector.detect(frame.rgb)
        samples.append((time.perf_counter() - start) * 1000)
    return round(float(np.median(samples)), 2)


def ros_latency_bench(
    duration_s: float = 10.0,
    rate_hz: float = 30.0,
    overrides: Sequence[str] = (),
    config_file: str | None = None,
    warmup_s: float = 2.0,
    startup_timeout_s: float = 60.0,
) -> dict[str, Any]:
    """Measure the node on loopback; returns a JSON-ready report (see module docstring).

    ``config_file`` and ``overrides`` are the vlaskills config (as ``--config`` and
    ``--set``) of both the node and the detector timed alone. About
    ``warmup_s + duration_s + 10`` seconds (start-up included)."""
    env = loopback_env()
    from diagnostic_msgs.msg import DiagnosticArray
    from vision_msgs.msg import Detection2DArray

    from ..samples import sample_frame
    from ..sources.conversions import stamp_to_nanoseconds

    frame = sample_frame()[0]
    detector_ms = _detector_ms(config_file, overrides, frame)
    prefix = f"/vlaskills_bench_{os.getpid()}"
    params = {**camera_params(prefix), "continuous.max_rate": "1000.0", "target_query": "''"}
    proc = NodeProcess(BENCH_NODE, params, config_file, overrides, env)
    latencies: list[tuple[float, float]] = []  # (receipt monotonic, latency ms)
    recording = threading.Event()
    answered: set[int] = set()

    def on_detections(msg: Any) -> None:
        now_ns = time.time_ns()
        stamp = stamp_to_nanoseconds(msg.header.stamp)
        if recording.is_set() and stamp not in answered:
            answered.add(stamp)
            latencies.append((time.monotonic(), (now_ns - stamp) / 1e6))

    node_side: dict[str, Any] = {}

    def on_diagnostics(msg: Any) -> None:
        for status in msg.status:
            if status.name.startswith(BENCH_NODE):
                values = {kv.key: kv.value for kv in status.values}
                if "continuous" in values:
                    node_side.update(json.loads(values["continuous"]))

    published: list[int] = []
    try:
        client = BenchClient("vlaskills_bench_client", frame, prefix)
        try:
            node = client.node
            node.create_subscription(Detection2DArray, f"{prefix}/detections", on_detections, 50)
            node.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 10)
            camera = client.camera
            start = time.monotonic()
            while not latencies and time.monotonic() - start < startup_timeout_s:
                if proc.exited():
                    raise RuntimeError(f"the node exited: {proc.log_text()[-2000:]}")
                recording.set()
                camera.publish()
                time.sleep(0.1)
            if not latencies:
                raise RuntimeError(f"no detections from the node within {startup_timeout_s:.0f} s")
            latencies.clear()
            answered.clear()
            period = 1.0 / rate_hz
            begin = time.monotonic()
            next_time = begin
            measuring = False
            while (now := time.monotonic()) - begin < warmup_s + duration_s:
                if not measuring and now - begin >= warmup_s:
                    latencies.clear()
                    published.clear()
                    measuring = True
                    measure_start = now
                stamp = camera.publish()
                published.append(stamp_to_nanoseconds(stamp))
                next_time += period
                time.sleep(max(0.0, next_time - time.monotonic()))
            measured_s = time.monotonic() - measure_start
            time.sleep(0.5)  # the last answers
        finally:
            recording.clear()
            client.close()
    finally:
        proc.stop()
    values = [ms for _, ms in latencies]
    third = max(len(values) // 3, 1)
    trend = float(np.median(values[-third:]) - np.median(values[:third])) if values else 0.0
    stats = _percentiles(values)
    median = stats["median"]
    # the node's own detector time during the run (same load as the latency) is the
    # fair baseline; the detector timed alone beforehand is reported beside it
    inference = node_side.get("median_inference_ms") or detector_ms
    overhead = None if median is None else round(median - inference, 2)
    return {
        "width": frame.width,
        "height": frame.height,
        "rate_hz": rate_hz,
        "duration_s": round(measured_s, 2),
        "frames_published": len(published),
        "detections_received": len(values),
        "publish_rate_hz": round(len(published) / measured_s, 2),
        "detection_rate_hz": round(len(values) / measured_s, 2),
        "frames_skipped": max(len(published) - len(values), 0),
        "latency_ms": stats,
        "detector_ms": detector_ms,
        "node_inference_ms": node_side.get("median_inference_ms"),
        "node_arrival_to_publish_ms": node_side.get("median_latency_ms"),
        "overhead_ms": overhead,
        "latency_trend_ms": round(trend, 2),
        "target": f"median latency <= node_inference_ms + {TARGET_OVERHEAD_MS:.0f} ms, no backlog",
        "meets_target": overhead is not None
        and overhead <= TARGET_OVERHEAD_MS
        and trend < TARGET_OVERHEAD_MS,
        "transport": "Fast DDS, config/fastdds_localhost.xml (shared memory + UDP 127.0.0.1)",
    }


def format_ros_report(report: dict[str, Any]) -> str:
    lat = report["latency_ms"]
    return (
        f"ROS 2 loopback ({report['width']}x{report['height']} at {report['rate_hz']:.0f} Hz, "
        f"{report['duration_s']:.0f} s): {report['detections_received']}/"
        f"{report['frames_published']} frames answered ({report['detection_rate_hz']:.1f} Hz); "
        f"latency median {lat['median']} ms, p95 {lat['p95']} ms; node inference "
        f"{report['node_inference_ms']} ms (alone {report['detector_ms']} ms); overhead "
        f"{report['overhead_ms']} ms; trend {report['latency_trend_ms']} ms; "
        f"target met: {report['meets_target']}"
    )
