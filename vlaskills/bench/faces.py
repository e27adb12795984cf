"""The Middlebury chain through the faces: what a ROS action and an MCP call add.

The ``faces`` section of ``vlaskills bench``: ``find_object`` "the motorcycle" with the
configured (default: learned) mask and pose from depth on the native 741x500
Middlebury RGB-D frame, each run on a new frame (:func:`.chain.camera_frames`), timed

- ``direct_ms``: :meth:`SkillServer.run` on a frame in memory, in this process;
- ``mcp``: ``tools/call find_object`` over stdio with the official client against
  ``vlaskills serve``, naming a PNG + a ``.npy`` depth file (decoding the PNG and the
  depth, checking them, JSON both ways: all counted), one file per run;
- ``ros``: a FindObject goal to a real ``vlaskills ros`` node in a child process on
  loopback DDS (:mod:`vlaskills.ros.env`), whose camera topics this process feeds at
  ``rate_hz`` (rgb8 + 32FC1 depth + CameraInfo): goal sent → result received.

Direct and face calls alternate, so machine load drifts over both alike; a face's
``overhead_ms`` is the median of the paired differences (face − direct, target ≤ 10 ms),
``overhead_vs_own_ms`` the face's round trip minus the skill time that server reports
in the same answer (its ``timing_ms``): what the face adds, free of cross-process noise.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from .chain import FRAME_NOTE, camera_frames, skill_ms
from .measure import measure, summarize

__all__ = ["FACE_QUERY", "TARGET_OVERHEAD_MS", "faces_bench", "format_faces"]

FACE_QUERY = "the motorcycle"  # found on the frame: the whole path, mask and pose included
TARGET_OVERHEAD_MS = 10.0


def _server(config_file: str | None, overrides: Sequence[str]) -> Any:
    from ..serving.server import SkillServer

    server = SkillServer.from_config(config_file, overrides)
    server.load()
    return server


def _row(face: list[float], direct: list[float], own: list[float]) -> dict[str, Any]:
    paired = [f - d for f, d in zip(face, direct, strict=True)]
    overhead = round(float(np.median(paired)), 3) if paired else None
    return {
        "round_trip": summarize(face) if face else None,
        "direct": summarize(direct) if direct else None,
        "overhead_ms": overhead,
        "overhead_p95_ms": round(float(np.percentile(paired, 95)), 3) if paired else None,
        "overhead_vs_own_ms": summarize(own) if own else None,
        "target_ms": TARGET_OVERHEAD_MS,
        "meets_target": overhead is not None and overhead <= TARGET_OVERHEAD_MS,
    }


# --- MCP --------------------------------------------------------------------------------------
def mcp_face(
    repeat: int, config_file: str | None = None, overrides: Sequence[str] = ()
) -> dict[str, Any]:
    """Paired direct / MCP-over-stdio finds on new native Middlebury frames (see module)."""
    import anyio
    import cv2

    from ..samples import middlebury_frame

    native = middlebury_frame()
    assert native.intrinsics is not None and native.depth is not None
    k = native.intrinsics
    server = _server(config_file, overrides)
    with tempfile.TemporaryDirectory(prefix="vlaskills-faces-") as tmp:
        folder = Path(tmp)
        depth = folder / "depth.npy"
        np.save(depth, native.depth)
        images = []  # one file per run, each its own content, written before timing
        for i, frame in zip(range(repeat + 2), camera_frames(native, start=2000), strict=False):
            images.append(folder / f"frame_{i:04d}.png")
            cv2.imwrite(str(images[-1]), frame.rgb[:, :, ::-1])
        serve = ["--image-root", tmp, *(["--config", config_file] if config_file else [])]
        for item in overrides:
            serve += ["--set", item]

        async def paired() -> tuple[list[float], list[float], list[float], str]:
            from ..client import SkillClient, Source

            direct, face, own = [], [], []
            outcome = ""
            frames = camera_frames(native, start=3000)
            async with SkillClient.stdio(*serve) as client:
                for i, image in enumerate(images):
                    frame = next(frames)
                    start = time.perf_counter()
                    server.run("find_object", frame, {"query": FACE_QUERY})
                    d = (time.perf_counter() - start) * 1000
                    source = Source.file(str(image), str(depth), (k.fx, k.fy, k.cx, k.cy))
                    start = time.perf_counter()
                    reply = await client.find_object(FACE_QUERY, source)
                    m = (time.perf_counter() - start) * 1000
                    outcome = "ok" if reply.ok else str(reply.failure and reply.failure.code)
                    if i >= 2:  # two warm-up rounds: the models load on both sides
                        direct.append(d)
                        face.append(m)
                        own.append(m - skill_ms(reply.timing_ms or {}))
            return direct, face, own, outcome

        direct, face, own, outcome = anyio.run(paired)
        from ..sources.files import load_frame

        # what the server's reading costs of that: the PNG + .npy decoded and checked
        decode = measure(partial(load_frame, images[0], depth, k), max(3, repeat), warmup=1)
    return {"transport": "stdio", "outcome": outcome, "decode": decode, **_row(face, direct, own)}


# --- ROS --------------------------------------------------------------------------------------
def ros_face(
    repeat: int,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
    rate_hz: float = 15.0,
    startup_timeout_s: float = 90.0,
) -> dict[str, Any]:
    """Paired direct / FindObject-goal finds; the node's camera fed the native frame."""
    from ..samples import middlebury_frame
    from .ros_node import GOAL_NODE, BenchClient, NodeProcess, goal_node_params, loopback_env

    env = loopback_env(find_object=True)
    native = middlebury_frame()
    server = _server(config_file, overrides)
    prefix = f"/vlaskills_faces_{os.getpid()}"
    node = NodeProcess(GOAL_NODE, goal_node_params(prefix), config_file, overrides, env)
    direct, face, own = [], [], []
    outcome = ""
    try:
        client = BenchClient("vlaskills_faces_client", native, prefix, find_object=True)
        try:
            client.feed(rate_hz)
            client.wait_for_server(node, startup_timeout_s)
            frames = camera_frames(native, start=4000)
            for i in range(repeat + 2):
                start = time.perf_counter()
                server.run("find_object", next(frames), {"query": FACE_QUERY})
                d = (time.perf_counter() - start) * 1000
                answer = client.find(FACE_QUERY)
                if answer.outcome == "rejected":
                    raise RuntimeError("the node rejected the goal")
                outcome = answer.outcome
                if i >= 2:  # two warm-up rounds: the node activates and loads its models
                    direct.append(d)
                    face.append(answer.ms)
                    own.append(answer.ms - skill_ms(answer.timing_ms))
        finally:
            client.close()
    finally:
        node.stop()
    return {
        "transport": "Fast DDS loopback (config/fastdds_localhost.xml)",
        "camera_rate_hz": rate_hz,
        "outcome": outcome,
        **_row(face, direct, own),
    }


def faces_bench(
    repeat: int = 10,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
    *,
    ros: bool | None = None,
) -> dict[str, Any]:
    """The ``faces`` section: MCP always, ROS where rclpy and the interfaces are built
    (``ros`` None) or when asked (True)."""
    import importlib.util

    out: dict[str, Any] = {
        "query": FACE_QUERY,
        "frame": "Middlebury 2014 motorcycle RGB-D, native 741x500; " + FRAME_NOTE,
        "runs": repeat,
        "mcp": mcp_face(repeat, config_file, overrides),
    }
    if ros is None:
        ros = bool(importlib.util.find_spec("rclpy")) and bool(
            importlib.util.find_spec("vlaskills_interfaces")
        )
    if ros:
        out["ros"] = ros_face(repeat, config_file, overrides)
    return out


def format_faces(report: dict[str, Any]) -> list[str]:
    lines = [f"the Middlebury chain through the faces, find '{report['query']}':"]
    for face in ("mcp", "ros"):
        r = report.get(face)
        if not r:
            continue
        trip, direct, own = r["round_trip"] or {}, r["direct"] or {}, r["overhead_vs_own_ms"] or {}
        lines.append(
            f"  {face} ({r['transport']}): round trip {trip.get('median_ms', float('nan')):.1f} "
            f"ms (p95 {trip.get('p95_ms', float('nan')):.1f}) vs direct "
            f"{direct.get('median_ms', float('nan')):.1f} ms → +{r['overhead_ms']} ms paired "
            f"(p95 +{r['overhead_p95_ms']}), over its own skill time +"
            f"{own.get('median_ms', float('nan')):.1f} ms; target ≤ {r['target_ms']:.0f} ms "
            f"(→ {r['outcome']})"
            + (f"; reading the files {r['decode']['median_ms']:.1f} ms" if "decode" in r else "")
        )
    return lines
