"""Bad input on the command line is a usage error (exit 2, INVALID_INPUT), never
BACKEND_ERROR "internal error" (exit 1): issue 11, item 7, as a user runs it."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest


def run(*args: str, timeout: float = 120) -> tuple[int, dict | None, str]:
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", *args],
        capture_output=True,
        stdin=subprocess.DEVNULL,
        text=True,
        timeout=timeout,
        env=dict(os.environ),
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    payload = None
    if "--json" in args:
        lines = proc.stdout.strip().splitlines()
        assert len(lines) == 1, proc.stdout
        payload = json.loads(lines[0])
    return proc.returncode, payload, proc.stderr


def _png_claiming(width: int, height: int) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + data))
        return struct.pack(">I", len(data)) + kind + data + crc

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(b"\x00" * 1000))
        + chunk(b"IEND", b"")
    )


def _cases(tmp: Path, samples: Path) -> dict[str, tuple[list[str], str]]:
    coffee = str(samples / "coffee.png")
    (tmp / "bomb.png").write_bytes(_png_claiming(100_000, 100_000))
    np.savez(tmp / "depth.npz", depth=np.ones((400, 600), np.float32))
    (tmp / "depth.npz").rename(tmp / "depth.npy")
    (tmp / "binary.yaml").write_bytes(bytes(range(256)) * 8)
    (tmp / "nested.yaml").write_text("[" * 5000 + "]" * 5000)
    (tmp / "existing.txt").write_text("a report would overwrite this\n")
    (tmp / "dataset").mkdir()
    (tmp / "dataset" / "dataset.json").write_text('{"name": "bad", "frames": 7}')
    (tmp / "empty").mkdir()  # a valid dataset of no frames: eval runs through to the report
    (tmp / "empty" / "dataset.json").write_text('{"name": "empty", "frames": []}')
    (tmp / "device.png").symlink_to("/dev/full")
    find = ["find", coffee, "--query", "cup"]
    return {
        "decompression bomb": (["find", str(tmp / "bomb.png"), "--query", "cup"], "at most 50 MP"),
        "zip named .npy": (
            [*find, "--depth", str(tmp / "depth.npy"), "--intrinsics", "500,500,300,200"],
            "not a .npy array",
        ),
        "infinite box": (["verify", coffee, "--query", "cup", "--box=0,0,inf,inf"], "box"),
        "huge box": (["verify", coffee, "--query", "cup", "--box=0,0,1e300,1e300"], "box"),
        "intrinsics 1e308": ([*find, "--intrinsics", "1e308,1e308,300,200"], "outside"),
        "intrinsics 1e-300": ([*find, "--intrinsics", "1e-300,1e-300,300,200"], "outside"),
        "binary config": ([*find, "--config", str(tmp / "binary.yaml")], "not UTF-8 text"),
        "nested config": ([*find, "--config", str(tmp / "nested.yaml")], "nests deeper"),
        "binary tree spec": (["tree", "show", str(tmp / "binary.yaml")], "not UTF-8 text"),
        "nested tree spec": (
            ["tree", "run", str(tmp / "nested.yaml"), "--image", coffee, "--query", "cup"],
            "nests deeper",
        ),
        "annotate to a directory": ([*find, "--annotate", str(tmp)], "no known image extension"),
        "annotate unknown extension": (
            [*find, "--annotate", str(tmp / "out.xyz")],
            "no known image extension",
        ),
        "annotate to a device": ([*find, "--annotate", str(tmp / "device.png")], "a device"),
        "eval report onto a file": (
            ["eval", str(tmp / "empty"), "--report", str(tmp / "existing.txt")],
            "exists and is not a folder",
        ),
        "dataset frames 7": (["eval", str(tmp / "dataset")], "'frames' must be a list"),
        "serve port 99999": (["serve", "--http", "--port", "99999"], "--port"),
        "serve image root missing": (
            ["serve", "--image-root", str(tmp / "no-such-dir")],
            "is not a directory",
        ),
        "serve root and opt-out": (
            ["serve", "--image-root", str(tmp), "--allow-any-path"],
            "not both",
        ),
    }


IDS = [
    "decompression bomb",
    "zip named .npy",
    "infinite box",
    "huge box",
    "intrinsics 1e308",
    "intrinsics 1e-300",
    "binary config",
    "nested config",
    "binary tree spec",
    "nested tree spec",
    "annotate to a directory",
    "annotate unknown extension",
    "annotate to a device",
    "eval report onto a file",
    "dataset frames 7",
    "serve port 99999",
    "serve image root missing",
    "serve root and opt-out",
]


@pytest.mark.parametrize("case", IDS)
def test_bad_input_is_a_usage_error_not_an_internal_error(samples: Path, tmp_path: Path, case: str):
    args, message = _cases(tmp_path, samples)[case]
    code, payload, _ = run(*args, "--json", timeout=120)
    assert payload is not None
    failure = payload["failure"]
    assert code == 2, payload
    assert payload["ok"] is False and failure["code"] == "INVALID_INPUT", payload
    assert "internal error" not in failure["message"]
    assert message in failure["message"], failure["message"]
    assert len(failure["message"]) < 500


def test_annotate_is_checked_before_the_models_run(samples: Path, tmp_path: Path):
    """The usage error comes before the (seconds-long) detection, and writes nothing."""
    code, payload, _ = run(
        "find", str(samples / "coffee.png"), "--query", "cup", "--annotate",
        str(tmp_path / "out.xyz"), "--json",
    )  # fmt: skip
    assert code == 2 and "timing_ms" not in payload and not (tmp_path / "out.xyz").exists()
