"""Real `vlaskills serve` subprocesses and the official MCP client, over stdio and HTTP."""

from __future__ import annotations

import argparse
import os
import queue
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ASSETS = Path(__file__).parent / "assets"
COFFEE_CUP = [178, 18, 418, 305]
TOKEN = "test-token-3f9c"


def serve_command() -> list[str]:
    """`python -m vlaskills serve` once the CLI has it, else the same server module directly."""
    from vlaskills.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    if "serve" in sub.choices:
        return [sys.executable, "-m", "vlaskills", "serve"]
    return [sys.executable, "-m", "vlaskills.mcp"]


def stdio_params(*args: str, env: dict[str, str] | None = None) -> Any:
    from mcp import StdioServerParameters

    from vlaskills.client import SkillClient

    command = serve_command()
    client = SkillClient.stdio(*args, command=command, env=env)
    params = client.target
    assert isinstance(params, StdioServerParameters)
    return params


def iou(a: list[float], b: list[float]) -> float:
    from vlaskills.perception.boxes import box_iou

    return float(box_iou(np.array([a]), np.array([b]))[0, 0])


class HttpServer:
    """`serve --http --port 0 ...` in a subprocess; ``url`` once it listens."""

    def __init__(self, *args: str, env: dict[str, str] | None = None) -> None:
        self.proc = subprocess.Popen(
            [*serve_command(), "--http", "--port", "0", *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, **(env or {})},
        )
        self.log: list[str] = []
        lines: queue.Queue[str] = queue.Queue()
        self._drainer = threading.Thread(target=self._drain, args=(lines,), daemon=True)
        self._drainer.start()
        self.url = ""
        while not self.url:
            try:
                line = lines.get(timeout=60)
            except queue.Empty:
                self.stop()
                raise RuntimeError(f"server did not start: {''.join(self.log)}") from None
            if "listening on" in line:
                self.url = line.split("listening on ")[1].split()[0]

    def _drain(self, lines: queue.Queue[str]) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.log.append(line)
            lines.put(line)
        lines.put("")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
        self._drainer.join(10)
        assert self.proc.stderr is not None
        self.proc.stderr.close()


@pytest.fixture(scope="session")
def camera_dir(samples: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-image camera directory: the coffee photo."""
    folder = tmp_path_factory.mktemp("camera")
    (folder / "coffee.png").write_bytes((samples / "coffee.png").read_bytes())
    return folder


@pytest.fixture(scope="session")
def http_server(camera_dir: Path, samples: Path) -> Iterator[HttpServer]:
    # files are read only under --image-root (docs/security.md): the sample frames
    server = HttpServer("--token", TOKEN, "--camera", str(camera_dir), "--image-root", str(samples))
    yield server
    server.stop()


@pytest.fixture
def slow_site(tmp_path: Path) -> Path:
    """A site dir where the slow test detector is 'installed' with a real dist-info."""
    info = tmp_path / "vlaskills_slow_test-0.1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: vlaskills_slow_test\nVersion: 0.1.0\n"
    )
    (info / "entry_points.txt").write_text("[vlaskills]\nslow = slow_plugin\n")
    (tmp_path / "slow_plugin.py").write_text((ASSETS / "slow_plugin.py").read_text())
    return tmp_path
