"""The three entry points end with the same exit status for the same failure.

``vlaskills``, ``python -m vlaskills.mcp`` and ``python -m vlaskills.ros`` run as real
processes: an unknown option and a config file with an unknown key are usage errors
(2); a model cache with no models in it is a broken set-up (1) — for the MCP server
when ``--warmup`` loads the models, for the ROS node when autostart activates it.
Ctrl-C reaching a command is 130.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.serving import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_USAGE

try:
    import rclpy  # noqa: F401  (a cheap import: the ROS entry point needs it)
    import vlaskills_interfaces  # noqa: F401

    HAVE_ROS = True
except ImportError:
    HAVE_ROS = False

ENTRY_POINTS = {
    "vlaskills find": lambda image: ["vlaskills", "find", image, "--query", "cup"],
    "vlaskills serve": lambda image: ["vlaskills", "serve", "--warmup"],
    "python -m vlaskills.mcp": lambda image: ["vlaskills.mcp", "--warmup"],
    "python -m vlaskills.ros": lambda image: ["vlaskills.ros", "--localhost"],
}


def _run(entry: str, image: str, extra: list[str], timeout: float = 120) -> tuple[int, str]:
    module, *args = ENTRY_POINTS[entry](image)
    env = {k: v for k, v in os.environ.items() if k != "VLASKILLS_MODEL_CACHE"}
    proc = subprocess.run(
        [sys.executable, "-m", module, *args, *extra],
        capture_output=True,
        stdin=subprocess.DEVNULL,  # a server that did start would end on EOF (status 0)
        text=True,
        timeout=timeout,
        env=env,
    )
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return proc.returncode, proc.stderr


def _cases(tmp: Path) -> dict[str, tuple[list[str], int]]:
    bad_key = tmp / "bad_key.yaml"
    bad_key.write_text("detection:\n  no_such_key: 1\n")
    empty = tmp / "empty_cache"
    empty.mkdir()
    no_models = tmp / "no_models.yaml"
    no_models.write_text(f"model_cache: {empty}\n")
    return {
        "unknown option": (["--no-such-option"], EXIT_USAGE),
        "config with an unknown key": (["--config", str(bad_key)], EXIT_USAGE),
        "no model in the cache": (["--config", str(no_models)], EXIT_FAILURE),
    }


@pytest.mark.slow
@pytest.mark.parametrize(
    "case", ["unknown option", "config with an unknown key", "no model in the cache"]
)
def test_every_entry_point_exits_with_the_same_status(case: str, samples: Path, tmp_path: Path):
    extra, expected = _cases(tmp_path)[case]
    entries = [e for e in ENTRY_POINTS if HAVE_ROS or not e.endswith("vlaskills.ros")]
    statuses = {}
    for entry in entries:
        status, stderr = _run(entry, str(samples / "coffee.png"), extra)
        statuses[entry] = status
        assert status == expected, f"{entry}: exit {status}, expected {expected}\n{stderr[-2000:]}"
    assert len(set(statuses.values())) == 1, statuses
    if not HAVE_ROS:
        pytest.skip("rclpy is not installed: the ROS entry point was not run")


def _sigint_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("module", [["vlaskills", "serve"], ["vlaskills.mcp"]], ids=" ".join)
def test_ctrl_c_ends_a_serving_command_with_130(module: list[str]):
    """Ctrl-C reaching the command is CANCELLED: 130 (the ROS node handles SIGINT itself as
    its stop request and exits 0; docs/contract.md)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", *module],
        stdin=subprocess.PIPE,  # open: the stdio server waits for a client
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a shell runs background jobs with SIGINT ignored, and a child inherits that: the
        # command is started as a terminal starts it, with Ctrl-C's default action
        preexec_fn=_sigint_default,
    )
    try:
        assert proc.stderr is not None
        seen = []
        while not seen or "file access" not in seen[-1]:  # logged just before serving
            seen.append(proc.stderr.readline())
            assert seen[-1], "".join(seen)  # EOF: the server ended before serving
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == EXIT_INTERRUPTED, stderr[-2000:]
    assert "CANCELLED: interrupted" in stderr and "Traceback" not in stderr
