"""Every config field's declared range, enforced by every face (issue 11, items 9 and 10).

The range is declared once, on the section dataclass; the command line's ``--set``,
MCP ``set``, a ROS goal's ``overrides``, ROS parameters and tree leaves all refuse
a value outside it. Per-call overrides (MCP, ROS goals, tree leaves) come from one
allow-list: thresholds and role backends, never model paths, ``frames.*`` or
``model_cache``.
"""

from __future__ import annotations

import array
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.config import (
    Config,
    DetectionConfig,
    FramesConfig,
    GraspConfig,
    PoseConfig,
    SegmentationConfig,
    load_config,
    override_config,
)
from vlaskills.failures import ConfigError, FailureCode, SkillFailure
from vlaskills.overrides import check_call_override

BAD_VALUES = [
    ("detection.score_threshold", "2.0"),
    ("detection.score_threshold", "-1"),
    ("detection.score_threshold", ".nan"),
    ("detection.evidence_threshold", "1.5"),
    ("detection.max_detections", "0"),
    ("detection.max_detections", "-3"),
    ("detection.nms_iou", ".nan"),
    ("detection.nms_iou", "-1"),
    ("detection.nms_iou", "0"),
    ("pose.max_points", "0"),
    ("pose.min_points", "-1"),
    ("pose.outlier_mad_k", "0"),
    ("pose.max_depth", ".inf"),
    ("pose.min_valid_fraction", "2"),
    ("segmentation.fallback", "bogus"),
    ("segmentation.min_mask_fraction", "2"),
    ("grasp.max_opening", "-1"),
    ("grasp.max_opening", ".inf"),
    ("grasp.max_opening", "0"),
    ("grasp.clearance", "-0.01"),
    ("grasp.upright_tolerance_deg", "180"),
    ("verification.min_margin", ".nan"),
    ("grounding.ambiguity_margin", "-0.5"),
    ("frames.camera_rotation", "[0, 0, 0, 0]"),
    ("frames.camera_rotation", "[.nan, 0, 0, 1]"),
    ("frames.camera_rotation", "[0, 0, 1]"),
    ("frames.camera_rotation", "[0, 0, 0, 1, 0]"),
    ("frames.camera_rotation", "[0, 0, 0, 3]"),
    ("frames.camera_translation", "[0, .inf, 0]"),
    ("frames.camera_translation", "[0, 0]"),
]


@pytest.mark.parametrize(("key", "value"), BAD_VALUES)
def test_out_of_range_values_are_refused_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=rf"'{key}': expected") as info:
        load_config(overrides=[f"{key}={value}"])
    assert "got" in info.value.message  # says what it got


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("detection.score_threshold", "0"),
        ("detection.score_threshold", "1"),
        ("detection.max_detections", "1"),
        ("detection.nms_iou", "1"),
        ("pose.min_points", "1"),
        ("segmentation.fallback", "grabcut"),
        ("segmentation.min_mask_fraction", "0"),
        ("grasp.max_opening", "0.2"),
    ],
)
def test_values_at_the_edges_of_their_range_are_accepted(key, value):
    load_config(overrides=[f"{key}={value}"])


def test_a_near_unit_quaternion_is_normalised():
    config = load_config(overrides=["frames.camera_rotation=[0.7071, 0, 0, 0.7071]"])
    q = config.frames.camera_rotation
    assert math.isclose(math.hypot(*q), 1.0, abs_tol=1e-12)
    assert math.isclose(q[0], math.sqrt(0.5), abs_tol=1e-12)


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: DetectionConfig(score_threshold=2.0), "score_threshold"),
        (lambda: DetectionConfig(max_detections=0), "max_detections"),
        (lambda: PoseConfig(min_depth=2.0, max_depth=1.0), "max_depth"),
        (lambda: GraspConfig(max_opening=-1.0), "max_opening"),
        (lambda: GraspConfig(min_opening=0.2, max_opening=0.1), "min_opening"),
        (lambda: SegmentationConfig(fallback="bogus"), "fallback"),
        (lambda: FramesConfig(camera_rotation=(0.0, 0.0, 0.0, 0.0)), "camera_rotation"),
    ],
)
def test_sections_built_in_python_enforce_the_same_ranges(build, name):
    with pytest.raises(ValueError, match=name):
        build()


def test_ros_set_parameters_check_refuses_out_of_range_config_values():
    """The node's set-parameters callback runs NodeSettings.from_values on the new values:
    ``detection.score_threshold`` 2.0 used to answer successful."""
    from vlaskills.ros.params import NODE_PARAMS, NodeSettings, config_param_specs

    values = {p.name: p.default for p in NODE_PARAMS}
    values["overrides"] = []
    values.update({s.name: s.default for s in config_param_specs(load_config())})
    NodeSettings.from_values(values)  # the defaults pass
    for name, value in [
        ("detection.score_threshold", 2.0),
        ("detection.nms_iou", math.nan),
        ("pose.max_points", 0),
        ("frames.camera_rotation", [0.0, 0.0, 0.0, 0.0]),
        ("frames.camera_rotation", array.array("d", [0.0, 0.0, 0.0, 0.0])),  # as rclpy gives
        ("grasp.max_opening", -1.0),
    ]:
        with pytest.raises(ConfigError, match=rf"parameter '{name}'"):
            NodeSettings.from_values({**values, name: value})
    # rclpy's double arrays are checked too (they used to crash the callback: yaml.dump)
    NodeSettings.from_values({**values, "frames.camera_rotation": array.array("d", [0, 0, 0, 1])})


def test_ros_parameter_descriptions_state_the_declared_range():
    from vlaskills.ros.params import config_param_specs

    specs = {s.name: s for s in config_param_specs(Config())}
    assert specs["detection.score_threshold"].description.endswith("a number in [0, 1]")
    assert specs["detection.nms_iou"].description.endswith("a number in (0, 1]")
    assert "box" in specs["segmentation.fallback"].description


# --- per-call overrides: one allow-list --------------------------------------------------

NOT_PER_CALL = [
    "detector.mobilenet_ssd.model=/etc/passwd",
    "detector.mobilenet_ssd.threads=1",
    "detector.mobilenet_ssd.providers=[CUDAExecutionProvider]",
    "segmenter.u2netp.threshold=0.4",
    "model_cache=/tmp",
    "frames.base_frame=world",
    "frames.camera_rotation=[0, 0, 0, 1]",
    "zoom.grid=3",
    "detection=1",
]
PER_CALL = [
    "detection.score_threshold=0.2",
    "segmentation.fallback=grabcut",
    "pose.min_points=10",
    "grasp.max_opening=0.1",
    "segmenter.backend=box",
    "detector.backend=mobilenet_ssd",
]


@pytest.mark.parametrize("item", NOT_PER_CALL)
def test_the_per_call_list_refuses_paths_backend_parameters_and_frames(item):
    with pytest.raises(ConfigError, match="cannot be changed per call"):
        check_call_override(item)


@pytest.mark.parametrize("item", PER_CALL)
def test_the_per_call_list_accepts_thresholds_and_role_backends(item):
    check_call_override(item)
    override_config(Config(), [item])


@pytest.mark.parametrize("item", [*NOT_PER_CALL[:3], "frames.base_frame=world"])
def test_mcp_set_uses_the_per_call_list(item):
    from vlaskills.mcp.tools import ArgumentError, build_tools, check_arguments

    tool = build_tools()["find_object"]
    with pytest.raises(ArgumentError, match="cannot be changed per call"):
        check_arguments(tool, {"query": "cup", "set": [item]})


@pytest.mark.model
def test_mcp_set_out_of_range_is_an_argument_error(perception, samples: Path):
    from vlaskills.mcp.service import SkillService, ToolCallError

    service = SkillService(perception)
    args = {"query": "cup", "image": str(samples / "coffee.png")}
    for item in ["detection.score_threshold=2.0", "detection.nms_iou=.nan"]:
        checked = service.check("find_object", {**args, "set": [item]})
        with pytest.raises(ToolCallError, match="expected a number") as info:
            service.call("find_object", checked)
        assert info.value.code is FailureCode.INVALID_INPUT


@pytest.mark.model
@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("detector.mobilenet_ssd.model=/etc/passwd", "cannot be changed per call"),
        ("frames.camera_rotation=[0, 0, 0, 1]", "cannot be changed per call"),
        ("model_cache=/tmp", "cannot be changed per call"),
        ("detection.score_threshold=2.0", "expected a number in [0, 1]"),
        ("pose.max_points=0", "expected an integer"),
    ],
)
def test_ros_goal_overrides_use_the_per_call_list_and_the_ranges(perception, coffee, item, message):
    """A ROS goal's ``overrides`` used to accept a model path (the node's runner runs them)."""
    from vlaskills.ros.runner import SkillRunner

    runner = SkillRunner(perception.config, perception)
    outcome = runner.run("find_object", coffee, {"query": "cup"}, [item])
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.INVALID_INPUT
    assert message in outcome.message


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("detector.mobilenet_ssd.model=/etc/passwd", "cannot be changed per call"),
        ("frames.base_frame=world", "cannot be changed per call"),
        ("detection.score_threshold=2.0", "expected a number in [0, 1]"),
    ],
)
def test_tree_leaf_overrides_use_the_per_call_list(tmp_path: Path, item, message):
    from vlaskills.tree.spec import load_spec

    spec = tmp_path / "tree.yaml"
    spec.write_text(
        "name: t\nroot:\n  sequence:\n    children:\n"
        f"      - find_object: {{overrides: [{json.dumps(item)}]}}\n"
    )
    with pytest.raises(ConfigError, match="overrides") as info:
        load_spec(spec)
    assert message in info.value.message


def test_the_shipped_trees_use_only_per_call_overrides():
    from vlaskills.tree.spec import load_spec

    for path in sorted((Path(__file__).resolve().parents[1] / "config" / "trees").glob("*.yaml")):
        load_spec(path)


@pytest.mark.model
def test_cli_set_out_of_range_is_a_usage_error(samples: Path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "find",
            str(samples / "coffee.png"),
            "--query",
            "cup",
            "--set",
            "detection.score_threshold=2.0",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
        env=dict(os.environ),
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["ok"] is False and payload["failure"]["code"] == "INVALID_INPUT"
    assert "detection.score_threshold" in payload["failure"]["message"]
