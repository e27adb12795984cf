"""`vlaskills grasp` and `vlaskills tree run grasp_object.yaml` answer with the same grasp:
the tree's propose_grasp leaf runs the same skill-table entry on the object its find chose."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from vlaskills.samples import middlebury_frame

pytestmark = pytest.mark.model

ROOT = Path(__file__).resolve().parents[2]
TIMING_KEYS = {"timing_ms", "elapsed_ms"}


def _vlaskills(*args: str) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", *args, "--json"],
        capture_output=True,
        stdin=subprocess.DEVNULL,
        text=True,
        timeout=180,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return json.loads(proc.stdout)


def _untimed(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


@pytest.fixture(scope="module")
def middlebury_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The real Middlebury 2014 motorcycle RGB-D frame (native 741x500) as a user passes it."""
    frame = middlebury_frame()
    assert frame.depth is not None and frame.intrinsics is not None
    out = tmp_path_factory.mktemp("middlebury")
    image, depth = out / "motorcycle.png", out / "motorcycle_depth.npy"
    cv2.imwrite(str(image), frame.rgb[:, :, ::-1])
    np.save(depth, frame.depth)
    k = frame.intrinsics
    return {"image": str(image), "depth": str(depth), "intrinsics": f"{k.fx},{k.fy},{k.cx},{k.cy}"}


def test_grasp_command_and_grasp_tree_give_the_same_grasp(middlebury_files):
    files = middlebury_files
    frame_args = ("--depth", files["depth"], "--intrinsics", files["intrinsics"])
    # the tiled second look stops at a time budget: on a loaded machine the two runs could
    # see different tiles; with room for every tile both see the same
    frame_args += ("--set", "zoom.budget_ms=60000")
    query = "the yellow bottle"  # grounded (a colour), found at the default threshold
    skill = _vlaskills("grasp", files["image"], "--query", query, *frame_args)
    tree = _vlaskills(
        "tree",
        "run",
        str(ROOT / "config" / "trees" / "grasp_object.yaml"),
        "--image",
        files["image"],
        "--query",
        query,
        *frame_args,
    )
    assert skill["ok"] is True and tree["result"]["status"] == "SUCCESS", tree
    plan = _untimed(skill["result"])
    assert set(plan) >= {"target", "pose", "grasp"} and plan["target"]["label"] == "bottle"
    outputs = _untimed(tree["result"]["outputs"])
    assert outputs["grasp"] == plan  # target, pose, pose_in_base?, grasp, grasp_in_base?
    # the localize leaf placed the same object at the same pose
    assert outputs["localization"] == {k: v for k, v in plan.items() if not k.startswith("grasp")}
    assert outputs["verification"]["passed"] is True
