"""What MCP costs: a find_object round trip through ``vlaskills serve`` vs the skill function.

Measured on the bench photo (scikit-image's coffee at 640x480, query "cup"),
same config on both sides (box masks by default, see :func:`mcp_overhead_bench`):

- ``direct_ms``: ``run_skill`` on a frame already in memory;
- ``direct_with_file_ms``: reading the PNG (``load_frame``) + ``run_skill`` —
  what the server does per call, minus the protocol;
- ``mcp_ms``: ``tools/call find_object`` over stdio with the official client,
  end to end (JSON-RPC, argument checks, worker thread, JSON payload);
- ``mcp_list_tools_ms``: a ``tools/list`` round trip, the protocol's floor here.

``overhead_ms`` = mcp − direct, ``ratio`` = mcp / direct (medians).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Awaitable, Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["format_overhead", "mcp_overhead_bench"]

QUERY = "cup"


def _median_ms(samples: list[float]) -> float:
    return round(float(np.median(samples)) * 1000, 3)


def mcp_overhead_bench(
    repeat: int = 20,
    config: str | None = None,
    overrides: Iterable[str] = (),
    *,
    box_masks: bool = True,
) -> dict[str, Any]:
    """Medians (ms) of the direct call, the MCP round trip, and their ratio.

    Direct and MCP calls alternate, so machine load drifts over both alike;
    ``overhead_ms`` is the median of the paired differences. The protocol's
    cost does not depend on the segmenter, so by default both sides use box
    masks (``box_masks``): a learned segmenter's run-to-run spread (±100 ms
    here) would hide a cost of a few milliseconds.
    """
    import anyio
    import cv2

    from ..samples import sample_photo

    # the same photo every call: both sides run the skill, not a per-frame cache hit
    overrides = [
        *overrides,
        "frame_cache.size=0",
        *(["segmenter.backend=box"] if box_masks else []),
    ]
    photo, source = sample_photo()
    with tempfile.TemporaryDirectory(prefix="vlaskills-mcp-bench-") as tmp:
        image = Path(tmp) / "photo.png"
        cv2.imwrite(str(image), photo.rgb[:, :, ::-1])
        serve_args = ["--image-root", tmp, *(["--config", config] if config else [])]
        for item in overrides:
            serve_args += ["--set", item]
        times, ok = anyio.run(_paired_runs, image, config, overrides, serve_args, repeat)
    direct_ms, mcp_ms = _median_ms(times["direct"]), _median_ms(times["mcp"])
    paired = [m - d for m, d in zip(times["mcp"], times["direct"], strict=True)]
    return {
        "photo": source,
        "query": QUERY,
        "transport": "stdio",
        "segmenter": "box" if box_masks else "configured",
        "runs": repeat,
        "skill_ok": ok,
        "direct_ms": direct_ms,
        "direct_with_file_ms": _median_ms(times["direct_with_file"]),
        "mcp_ms": mcp_ms,
        "mcp_list_tools_ms": _median_ms(times["list_tools"]),
        "overhead_ms": _median_ms(paired),
        "ratio": round(mcp_ms / direct_ms, 3) if direct_ms > 0 else None,
    }


async def _paired_runs(
    image: Path, config: str | None, overrides: list[str], serve_args: list[str], repeat: int
) -> tuple[dict[str, list[float]], bool]:
    from ..client import SkillClient, Source
    from ..runtime import Perception
    from ..skills.registry import run_skill
    from ..sources.files import load_frame

    perception = Perception.from_config(config, overrides)
    frame = load_frame(image)
    args = {"query": QUERY}
    times: dict[str, list[float]] = {
        "direct": [],
        "direct_with_file": [],
        "mcp": [],
        "list_tools": [],
    }
    async with SkillClient.stdio(*serve_args) as client:
        source = Source.file(str(image))
        steps: dict[str, Callable[[], Any]] = {
            "direct": lambda: run_skill("find_object", perception, frame, args),
            "direct_with_file": lambda: run_skill(
                "find_object", perception, load_frame(image), args
            ),
            "mcp": lambda: client.find_object(QUERY, source),
            "list_tools": client.mcp.list_tools,
        }
        ok = False
        for i in range(repeat + 2):  # two warm-up rounds: model loads on both sides
            for name, step in steps.items():
                start = time.perf_counter()
                value = step()
                if isinstance(value, Awaitable):
                    value = await value
                if i >= 2:
                    times[name].append(time.perf_counter() - start)
                if name == "mcp":
                    ok = bool(value.ok)
    return times, ok


def format_overhead(report: dict[str, Any]) -> str:
    """One line for ``vlaskills bench``'s text report."""
    r = report
    return (
        f"MCP round trip ({r['transport']}, find_object): {r['mcp_ms']:.1f} ms vs direct "
        f"{r['direct_ms']:.1f} ms: +{r['overhead_ms']:.1f} ms, x{r['ratio']:.3f} "
        f"(reading the PNG {r['direct_with_file_ms'] - r['direct_ms']:.1f} ms, "
        f"tools/list {r['mcp_list_tools_ms']:.1f} ms)"
    )


if __name__ == "__main__":  # pragma: no cover - `python -m vlaskills.bench.mcp [repeat]`
    import json

    result = mcp_overhead_bench(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
    print(json.dumps(result, indent=2))
    print(format_overhead(result))
