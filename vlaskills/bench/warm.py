"""Cold and warm: what a one-shot CLI find costs over its floor, what a server's first call
costs over its later ones, and what a serving process holds in memory.

The ``warm`` section of ``vlaskills bench``:

- ``cli``: ``vlaskills find coffee.png --query mug --json`` in a new process (wall time
  and peak RSS from ``wait4``) against the floor in the same run, a process that only
  imports numpy, cv2 and onnxruntime and loads the configured detector; the two
  alternate, medians of ``repeat`` pairs;
- ``mcp``: ``vlaskills serve`` over stdio (it warms every model at start): the first
  ``capabilities`` and ``find_object`` calls vs later finds (each on a new PNG), and the
  server's RSS (``VmRSS``/``VmHWM`` of the child) after them;
- ``ros``: a ``vlaskills ros`` node in a child process on loopback DDS (it warms on
  activate), fed the Middlebury camera: the first FindObject goal vs later ones, and
  the node's RSS after them.

``load`` is ``os.getloadavg()`` at the start and the end: other jobs on the same cores
inflate every wall time, the floor's too.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .ros_node import GoalAnswer, NodeProcess

__all__ = ["format_warm", "warm_bench", "warm_section"]

FIND_QUERY = "mug"  # an exact label match on the coffee photo: no embedding needed
FLOOR = (
    "import numpy, cv2, onnxruntime\n"
    "from vlaskills.runtime import Perception\n"
    "Perception.from_config({config!r}, {overrides!r}).detector.load()\n"
)


# Runs argv[1:] and prints its wall ms, peak RSS (KiB) and exit status. A fork copies the
# forking process' pages into the child's high-water mark before it execs: forked from a
# large process (pytest, the bench with its models) every child "peaked" at its parent's
# size. Forked from this small launcher instead, the peak is the command's own.
_LAUNCHER = (
    "import os, subprocess, sys, time\n"
    "start = time.perf_counter()\n"
    "proc = subprocess.Popen(sys.argv[1:], stdout=subprocess.DEVNULL, "
    "stderr=subprocess.DEVNULL)\n"
    "_, status, usage = os.wait4(proc.pid, 0)\n"
    "wall = (time.perf_counter() - start) * 1000\n"
    "print(wall, usage.ru_maxrss, os.waitstatus_to_exitcode(status))\n"
)


def _run_child(command: list[str]) -> tuple[float, float, int]:
    """(wall ms, peak RSS MB, exit status) of ``command`` in a new process."""
    out = subprocess.run(
        [sys.executable, "-c", _LAUNCHER, *command], capture_output=True, text=True, check=True
    )
    wall, peak_kib, status = out.stdout.split()
    return float(wall), int(peak_kib) / 1024, int(status)


def _median(values: Sequence[float]) -> float | None:
    return round(float(np.median(values)), 1) if values else None


def _memory_mb(pid: int) -> dict[str, float]:
    """VmRSS (now) and VmHWM (peak) of process ``pid``, MB."""
    out: dict[str, float] = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[{"VmRSS": "rss_mb", "VmHWM": "peak_mb"}[key]] = round(
                int(value.split()[0]) / 1024, 1
            )
    return out


def _children() -> list[int]:
    """Direct child processes of this one (the stdio MCP server the client started)."""
    me, found = os.getpid(), []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == me:
                found.append(int(entry.name))
    return found


def cli_bench(repeat: int, config_file: str | None, overrides: Sequence[str]) -> dict[str, Any]:
    """Cold CLI find vs the import-and-load floor, alternating (see the module)."""
    from ..samples import sample_photo

    photo, _ = sample_photo()
    with tempfile.TemporaryDirectory(prefix="vlaskills-warm-") as tmp:
        import cv2

        image = Path(tmp) / "coffee.png"
        cv2.imwrite(str(image), photo.rgb[:, :, ::-1])
        find = [sys.executable, "-m", "vlaskills", "find", str(image), "--query", FIND_QUERY]
        find += ["--json", *(["--config", config_file] if config_file else [])]
        for item in overrides:
            find += ["--set", item]
        floor = [sys.executable, "-c", FLOOR.format(config=config_file, overrides=list(overrides))]
        rows: dict[str, list[tuple[float, float, int]]] = {"find": [], "floor": []}
        for _ in range(repeat):
            rows["find"].append(_run_child(find))
            rows["floor"].append(_run_child(floor))
    out: dict[str, Any] = {}
    for name, runs in rows.items():
        out[name] = {
            "wall_ms": _median([r[0] for r in runs]),
            "peak_rss_mb": _median([r[1] for r in runs]),
            "exit": sorted({r[2] for r in runs}),
        }
    find_ms, floor_ms = out["find"]["wall_ms"], out["floor"]["wall_ms"]
    out["over_floor_ms"] = (
        None if find_ms is None or floor_ms is None else round(find_ms - floor_ms, 1)
    )
    return out


def mcp_bench(repeat: int, config_file: str | None, overrides: Sequence[str]) -> dict[str, Any]:
    """First capabilities / find over stdio vs later finds, and the server's RSS."""
    import anyio
    import cv2

    from ..client import SkillClient, Source
    from ..samples import sample_photo

    photo, _ = sample_photo()
    with tempfile.TemporaryDirectory(prefix="vlaskills-warm-") as tmp:
        images = []
        for i in range(repeat + 1):  # one file per call: a new frame each (no cached results)
            rgb = photo.rgb.copy()
            rgb[0, 0, 0] = i % 251
            images.append(Path(tmp) / f"coffee_{i:03d}.png")
            cv2.imwrite(str(images[-1]), rgb[:, :, ::-1])
        serve = ["--image-root", tmp, *(["--config", config_file] if config_file else [])]
        for item in overrides:
            serve += ["--set", item]

        async def calls() -> dict[str, Any]:
            started = time.perf_counter()
            async with SkillClient.stdio(*serve) as client:
                ready_ms = (time.perf_counter() - started) * 1000
                start = time.perf_counter()
                await client.mcp.call_tool("capabilities", {})  # not an envelope: raw
                capabilities_ms = (time.perf_counter() - start) * 1000
                finds = []
                for image in images:
                    start = time.perf_counter()
                    await client.find_object(FIND_QUERY, Source.file(str(image)))
                    finds.append((time.perf_counter() - start) * 1000)
                memory = [_memory_mb(pid) for pid in _children()]
            return {
                "start_ms": round(ready_ms, 1),  # the process starts and warms its models
                "first_capabilities_ms": round(capabilities_ms, 1),
                "first_find_ms": round(finds[0], 1),
                "later_find_ms": _median(finds[1:]),
                "server_memory": max(memory, key=lambda m: m.get("rss_mb", 0.0), default={}),
            }

        return anyio.run(calls)


def ros_bench(repeat: int, config_file: str | None, overrides: Sequence[str]) -> dict[str, Any]:
    """First FindObject goal vs later ones on a node that warmed on activate; its RSS."""
    from ..samples import middlebury_frame
    from .ros_node import GOAL_NODE, BenchClient, goal_node_params, loopback_env

    env = loopback_env(find_object=True)
    native = middlebury_frame()
    prefix = f"/vlaskills_warm_{os.getpid()}"
    node = NodeProcess(GOAL_NODE, goal_node_params(prefix), config_file, overrides, env)
    try:
        client = BenchClient("vlaskills_warm_client", native, prefix, find_object=True)
        try:
            client.feed(15.0)  # a 15 Hz camera: every goal finds a fresh frame
            started = time.perf_counter()
            client.wait_for_server(node, 120)
            _wait_until_active(node, started)
            active_ms = (time.perf_counter() - started) * 1000
            goals: list[GoalAnswer] = []
            while len(goals) < repeat + 1 and time.perf_counter() - started < 300:
                answer = client.find("the motorcycle")
                if answer.outcome == "rejected" or (
                    not goals and answer.outcome == "NO_CAMERA_INFO"
                ):
                    time.sleep(0.2)  # not active yet, or no frame yet: not a goal that ran
                    continue
                goals.append(answer)
            memory = _memory_mb(node.pid)
        finally:
            client.close()
    finally:
        node.stop()
    return {
        "active_ms": round(active_ms, 1),  # started, configured, models loaded and warmed
        "first_goal_ms": round(goals[0].ms, 1) if goals else None,
        "later_goal_ms": _median([g.ms for g in goals[1:]]),
        "first_goal_stages": {k: round(v, 1) for k, v in goals[0].timing_ms.items() if "." not in k}
        if goals
        else {},
        "outcomes": sorted({g.outcome for g in goals}),
        "node_memory": memory,
    }


def _wait_until_active(node: NodeProcess, started: float) -> None:
    """Until the node logs that it is active (models loaded and warmed): a goal sent
    before then would wait for it."""
    while "active: models loaded" not in node.log_text():
        if node.exited() or time.perf_counter() - started > 120:
            raise RuntimeError("the node did not activate")
        time.sleep(0.2)


def warm_bench(
    repeat: int = 5,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
    faces: Sequence[str] = ("cli", "mcp", "ros"),
) -> dict[str, Any]:
    """The ``warm`` section (see the module); a face whose extra is missing says why."""
    report: dict[str, Any] = {"load_start": [round(v, 2) for v in os.getloadavg()]}
    benches = {"cli": cli_bench, "mcp": mcp_bench, "ros": ros_bench}
    for face in faces:
        try:
            report[face] = benches[face](repeat, config_file, overrides)
        except ImportError as exc:  # the [mcp] or [ros] extra, or the built interfaces
            report[face] = {"skipped": f"{type(exc).__name__}: {exc}"}
    report["load_end"] = [round(v, 2) for v in os.getloadavg()]
    return report


def warm_section(args: Any) -> dict[str, Any]:
    """``vlaskills bench``'s ``warm`` section from its arguments (repeat, config, --set)."""
    return warm_bench(max(3, args.repeat // 6), args.config, args.overrides)


def format_warm(report: dict[str, Any]) -> list[str]:
    lines = [f"warm (load {report['load_start']} → {report['load_end']}):"]
    cli = report.get("cli", {})
    if "find" in cli:
        lines.append(
            f"  cold CLI find {cli['find']['wall_ms']} ms, {cli['find']['peak_rss_mb']} MB peak; "
            f"floor (import + detector load) {cli['floor']['wall_ms']} ms, "
            f"{cli['floor']['peak_rss_mb']} MB: +{cli['over_floor_ms']} ms"
        )
    mcp = report.get("mcp", {})
    if "first_find_ms" in mcp:
        lines.append(
            f"  MCP: start {mcp['start_ms']} ms; first capabilities {mcp['first_capabilities_ms']} "
            f"ms, first find {mcp['first_find_ms']} ms, later {mcp['later_find_ms']} ms; "
            f"server {mcp['server_memory']}"
        )
    ros = report.get("ros", {})
    if "first_goal_ms" in ros:
        lines.append(
            f"  ROS: active after {ros['active_ms']} ms; first goal {ros['first_goal_ms']} ms, "
            f"later {ros['later_goal_ms']} ms "
            f"{ros['outcomes']}; node {ros['node_memory']}; first goal's stages "
            f"{ros['first_goal_stages']}"
        )
    for face in ("cli", "mcp", "ros"):
        if "skipped" in report.get(face, {}):
            lines.append(f"  {face}: skipped ({report[face]['skipped']})")
    return lines


if __name__ == "__main__":  # python -m vlaskills.bench.warm [REPEAT] [FACE...]
    args = sys.argv[1:]
    result = warm_bench(int(args[0]) if args else 5, faces=tuple(args[1:]) or ("cli", "mcp", "ros"))
    print(json.dumps(result), file=sys.stderr)
    print("\n".join(format_warm(result)))
