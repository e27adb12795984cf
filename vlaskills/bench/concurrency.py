"""Several planners at once: four MCP clients over streamable HTTP against one server.

The ``concurrency`` section of ``vlaskills bench``. One ``vlaskills serve --http`` on
loopback (a child process); first one client alone (``single``: its latency is the
service time), then ``clients`` (4) official MCP clients at once, each calling
``find_object`` "the motorcycle" on the native Middlebury RGB-D frame ``calls`` times
back to back, each call naming its own PNG (+ the ``.npy`` depth), so no per-frame
cache spans calls. Reported:

- ``latency``: every concurrent call's round trip (median, p95);
- ``throughput_calls_per_s``: calls answered / wall time of the concurrent phase, beside
  ``single_throughput_calls_per_s`` (1000 / the lone client's median);
- ``per_client``: each client's calls, median and max latency, and max wait — a call's
  round trip minus the skill time the server reports for it (its ``timing_ms``): the
  time it spent queued behind the other clients' calls, plus the protocol. With the
  FIFO queue no client waits much longer than the others (``max_wait_ratio``: the
  largest per-client max wait over the smallest);
- ``refused``: calls answered BACKEND_UNAVAILABLE (the queue was full; none expected
  with four clients and the default ``serving.queue_length``).
"""

from __future__ import annotations

import queue
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .chain import camera_frames, skill_ms
from .measure import summarize

__all__ = ["CLIENTS", "concurrency_bench", "format_concurrency"]

CLIENTS = 4
QUERY = "the motorcycle"


class _Server:
    """``vlaskills serve --http --port 0`` as a child process; ``url`` once it listens."""

    def __init__(self, args: Sequence[str]) -> None:
        command = [sys.executable, "-m", "vlaskills", "serve", "--http", "--port", "0", *args]
        self.proc = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []

        def drain() -> None:
            assert self.proc.stderr is not None
            for line in self.proc.stderr:
                self.log.append(line)
                lines.put(line)
            lines.put("")

        self._drainer = threading.Thread(target=drain, daemon=True)
        self._drainer.start()
        self.url = ""
        while not self.url:
            try:
                line = lines.get(timeout=120)
            except queue.Empty:
                line = ""
            if not line:
                self.stop()
                raise RuntimeError(f"the HTTP server did not start: {''.join(self.log)[-2000:]}")
            if "listening on" in line:
                self.url = line.split("listening on ")[1].split()[0]

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
        self._drainer.join(10)
        if self.proc.stderr is not None:
            self.proc.stderr.close()


def concurrency_bench(
    calls: int = 5,
    clients: int = CLIENTS,
    config_file: str | None = None,
    overrides: Sequence[str] = (),
) -> dict[str, Any]:
    """Four clients at once, after one alone (see the module docstring)."""
    import anyio
    import cv2

    from ..samples import middlebury_frame

    native = middlebury_frame()
    assert native.intrinsics is not None and native.depth is not None
    k = native.intrinsics
    with tempfile.TemporaryDirectory(prefix="vlaskills-concurrency-") as tmp:
        folder = Path(tmp)
        depth = folder / "depth.npy"
        np.save(depth, native.depth)
        single_calls = max(3, calls)
        total = 2 + single_calls + clients * calls
        images = []
        for i, frame in zip(range(total), camera_frames(native, start=5000), strict=False):
            images.append(str(folder / f"frame_{i:04d}.png"))
            cv2.imwrite(images[-1], frame.rgb[:, :, ::-1])
        args = ["--image-root", tmp, *(["--config", config_file] if config_file else [])]
        for item in overrides:
            args += ["--set", item]
        server = _Server(args)
        try:
            result = anyio.run(_phases, server.url, images, str(depth), k, clients, calls)
        finally:
            server.stop()
    return {"clients": clients, "calls_per_client": calls, "query": QUERY, **result}


async def _phases(
    url: str, images: list[str], depth: str, k: Any, clients: int, calls: int
) -> dict[str, Any]:
    import anyio

    from ..client import SkillClient, Source
    from ..failures import FailureCode

    intrinsics = (k.fx, k.fy, k.cx, k.cy)
    files = iter(images)

    async def call(robot: Any) -> tuple[float, float, str]:
        source = Source.file(next(files), depth, intrinsics)
        start = time.perf_counter()
        reply = await robot.find_object(QUERY, source)
        ms = (time.perf_counter() - start) * 1000
        if reply.ok:
            outcome = "ok"
        else:
            assert reply.failure is not None
            outcome = reply.failure.code.value
        return ms, ms - skill_ms(reply.timing_ms or {}), outcome

    async with SkillClient.http(url) as robot:  # warm-up (models load), then alone
        for _ in range(2):
            await call(robot)
        alone = [(await call(robot))[0] for _ in range(len(images) - 2 - clients * calls)]

    rows: dict[int, list[tuple[float, float, str]]] = {i: [] for i in range(clients)}

    async def planner(i: int, ready: anyio.Event) -> None:
        async with SkillClient.http(url) as robot:
            await robot.mcp.list_tools()  # connected before the start signal
            connected.append(i)
            await ready.wait()
            for _ in range(calls):
                rows[i].append(await call(robot))

    connected: list[int] = []
    ready = anyio.Event()
    async with anyio.create_task_group() as group:
        for i in range(clients):
            group.start_soon(planner, i, ready)
        while len(connected) < clients:
            await anyio.sleep(0.01)
        start = time.perf_counter()
        ready.set()
    wall_s = time.perf_counter() - start
    latencies = [ms for r in rows.values() for ms, _, _ in r]
    per_client = {
        f"client{i}": {
            "calls": len(r),
            "median_ms": round(float(np.median([ms for ms, _, _ in r])), 1),
            "max_ms": round(max(ms for ms, _, _ in r), 1),
            "max_wait_ms": round(max(w for _, w, _ in r), 1),
        }
        for i, r in rows.items()
    }
    waits = [c["max_wait_ms"] for c in per_client.values()]
    outcomes = [o for r in rows.values() for _, _, o in r]
    single = summarize(alone)
    return {
        "single": single,
        "single_throughput_calls_per_s": round(1000 / single["median_ms"], 3),
        "latency": summarize(latencies),
        "throughput_calls_per_s": round(len(latencies) / wall_s, 3),
        "wall_s": round(wall_s, 2),
        "per_client": per_client,
        "max_wait_ms": max(waits),
        "max_wait_ratio": round(max(waits) / min(waits), 3) if min(waits) > 0 else None,
        "outcomes": {o: outcomes.count(o) for o in sorted(set(outcomes))},
        "refused": outcomes.count(FailureCode.BACKEND_UNAVAILABLE.value),
        "transport": "streamable HTTP on 127.0.0.1",
    }


def format_concurrency(r: dict[str, Any]) -> list[str]:
    lat, single = r["latency"], r["single"]
    lines = [
        f"{r['clients']} MCP clients at once over HTTP, {r['calls_per_client']} finds each "
        f"('{r['query']}', Middlebury 741x500 RGB-D): latency median {lat['median_ms']:.1f} ms, "
        f"p95 {lat['p95_ms']:.1f} ms; {r['throughput_calls_per_s']:.2f} calls/s "
        f"(one client alone: {single['median_ms']:.1f} ms, "
        f"{r['single_throughput_calls_per_s']:.2f} calls/s); refused {r['refused']}",
        "  per-client max wait (queue + protocol): "
        + ", ".join(f"{n} {c['max_wait_ms']:.0f} ms" for n, c in r["per_client"].items())
        + f" (max/min {r['max_wait_ratio']})",
    ]
    return lines


if __name__ == "__main__":  # pragma: no cover - `python -m vlaskills.bench.concurrency [calls]`
    import json

    report = concurrency_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
    print(json.dumps(report, indent=2))
    print("\n".join(format_concurrency(report)))
