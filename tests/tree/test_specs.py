"""YAML tree specs: validation that names the key and file, and end-to-end runs."""

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from vlaskills.config import load_config
from vlaskills.failures import ConfigError, FailureCode
from vlaskills.runtime import Perception
from vlaskills.tree import load_spec, run_tree
from vlaskills.types import CameraIntrinsics, Frame

ROOT = Path(__file__).resolve().parents[2]
TREES = ROOT / "config" / "trees"


@pytest.mark.parametrize("spec", sorted(TREES.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_specs_load(spec):
    assert load_spec(spec).name


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("root: {sequence: {children: []}}", "root.sequence.children: expected a list"),
        ("root: {sequence: {children: [{grab: {}}]}}", "unknown node type 'grab'"),
        ("root: {find_object: {query: 3}}", "root.find_object.query: expected a str"),
        ("root: {find_object: {qeury: cup}}", "root.find_object.qeury: unknown key"),
        ("root: {verify_object: {box: [1, a]}}", "root.verify_object.box: expected a list"),
        (
            "root: {propose_grasp: {max_opening: wide}}",
            "propose_grasp.max_opening: expected a float",
        ),
        ("root: {find_object: {overrides: [detection.bogus=1]}}", "detection.bogus"),
        ("name: x", "missing key 'root'"),
        ("roots: {}", "unknown key 'roots'"),
        ("root: [unclosed", "not valid YAML"),
    ],
)
def test_malformed_specs_name_the_key_and_file(tmp_path, text, message):
    path = tmp_path / "bad_tree.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_spec(path)
    assert message in str(info.value) and "bad_tree.yaml" in str(info.value)


def coffee_on_a_table() -> Frame:
    """scikit-image's coffee photo with a depth map drawn for it: the table top 25 cm
    from the camera, the cup (an ellipse over its pixels) 20 cm; fx = fy = 1400 px."""
    from skimage import data

    rgb = data.coffee()
    height, width = rgb.shape[:2]
    rows, cols = np.mgrid[0:height, 0:width]
    depth = np.full((height, width), 0.25, np.float32)
    depth[((cols - 297) / 120) ** 2 + ((rows - 160) / 140) ** 2 < 1] = 0.2
    k = CameraIntrinsics(1400.0, 1400.0, width / 2, height / 2, width=width, height=height)
    return Frame(rgb=rgb, depth=depth, intrinsics=k)


@pytest.mark.model
@pytest.mark.parametrize("query", ["mug", "the red cup", "coffee cup"])
def test_grasp_tree_verifies_a_plain_query_with_the_default_verifiers(model_store, query):
    """The verify leaf checks the noun by re-detection (and colours by the color
    verifier): a plain query needs no verifier the default config lacks."""
    frame = coffee_on_a_table()
    perception = Perception(models=model_store)
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, frame, query)
    assert outcome.status == "SUCCESS", outcome.failure
    verification = outcome.outputs["verification"]
    assert verification.passed and verification.checks[-1].verifier.endswith("re-detection")
    assert verification.description == query.removeprefix("the ")
    plan = outcome.outputs["grasp"]  # the propose_grasp skill's GraspPlan
    assert plan.localization.target.label == outcome.outputs["target"].label
    grasp = plan.grasp
    assert 0.15 < grasp.pose.position[2] < 0.3 and grasp.width <= 0.085


@pytest.mark.model
def test_a_lone_grasp_leaf_finds_the_query_itself(model_store, tmp_path):
    """No find before it: the propose_grasp leaf runs the whole skill on the query."""
    path = tmp_path / "grasp_only.yaml"
    path.write_text("root: {propose_grasp: {name: grasp}}")
    outcome = run_tree(load_spec(path), Perception(models=model_store), coffee_on_a_table(), "mug")
    assert outcome.status == "SUCCESS", outcome.failure
    plan = outcome.outputs["grasp"]
    assert plan.localization.target.label == "cup" and plan.grasp.width <= 0.085


def astronaut_against_a_wall() -> Frame:
    """scikit-image's astronaut photo with a flat depth map 1 m away (fx = fy = 600 px):
    enough for the tree to localize and grasp whatever its verify leaf lets through."""
    from skimage import data

    rgb = data.astronaut()
    height, width = rgb.shape[:2]
    depth = np.full((height, width), 1.0, np.float32)
    k = CameraIntrinsics(600.0, 600.0, width / 2, height / 2, width=width, height=height)
    return Frame(rgb=rgb, depth=depth, intrinsics=k)


HELMET = (280, 340, 512, 512)  # the astronaut's helmet, lower right (xyxy, by eye)


@pytest.mark.model
def test_grasp_tree_relaxed_retry_never_ends_on_another_object(model_store):
    """Astronaut: the strict find of "chair" fails (LOW_CONFIDENCE), the relaxed one (0.15)
    takes the fused detector's chair 0.16 on the helmet; re-detecting on its crop sees a
    person, not a chair, so the tree stops at verify instead of grasping the helmet."""
    perception = Perception(load_config(overrides=["grasp.max_opening=1.0"]), models=model_store)
    frame = astronaut_against_a_wall()
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, frame, "chair")
    feedback = dict(outcome.feedback)
    assert feedback["find"].startswith("LOW_CONFIDENCE")  # the strict attempt failed ...
    assert feedback["find relaxed"].startswith("found chair")  # ... and the retry took it
    assert outcome.status == "FAILURE" and "grasp" not in outcome.outputs
    assert outcome.failure.code is FailureCode.VERIFICATION_FAILED
    assert outcome.failure.evidence["leaf"] == "verify"
    x1, y1, x2, y2 = outcome.failure.evidence["target"]["bbox"]
    assert HELMET[0] <= (x1 + x2) / 2 <= HELMET[2] and HELMET[1] <= (y1 + y2) / 2 <= HELMET[3]
    noun = outcome.failure.evidence["checks"][0]
    assert noun["words"] == "chair" and not noun["passed"]


@pytest.mark.model
def test_grasp_tree_does_not_grasp_the_shuttle_model_as_a_bottle(model_store):
    perception = Perception(load_config(overrides=["grasp.max_opening=1.0"]), models=model_store)
    frame = astronaut_against_a_wall()
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, frame, "bottle")
    assert dict(outcome.feedback)["find relaxed"].startswith("found bottle")
    assert outcome.status == "FAILURE" and "grasp" not in outcome.outputs, outcome.outputs
    assert outcome.failure.code is FailureCode.VERIFICATION_FAILED


@pytest.mark.model
def test_impossible_query_surfaces_the_leafs_not_found_at_the_root(model_store, motorcycle):
    perception = Perception(models=model_store)
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, motorcycle, "laptop")
    assert outcome.status == "FAILURE"
    assert outcome.failure.code is FailureCode.NOT_FOUND
    assert outcome.failure.evidence["leaf"] == "find relaxed"
    assert outcome.failure.evidence["candidates"]


@pytest.mark.model
def test_tree_cli_run_and_show(tmp_path):
    spec = str(TREES / "grasp_object.yaml")
    show = subprocess.run(
        [sys.executable, "-m", "vlaskills", "tree", "show", spec],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert show.returncode == 0 and "find relaxed" in show.stdout
    dot = subprocess.run(
        [sys.executable, "-m", "vlaskills", "tree", "show", spec, "--dot"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert dot.stdout.startswith("digraph")
    frame = coffee_on_a_table()
    assert frame.depth is not None and frame.intrinsics is not None
    image, depth = tmp_path / "coffee.png", tmp_path / "coffee_depth.npy"
    cv2.imwrite(str(image), frame.rgb[:, :, ::-1])
    np.save(depth, frame.depth)
    k = frame.intrinsics
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "tree",
            "run",
            spec,
            "--image",
            str(image),
            "--depth",
            str(depth),
            "--intrinsics",
            f"{k.fx},{k.fy},{k.cx},{k.cy}",
            "--query",
            "mug",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)["result"]
    outputs = result["outputs"]
    assert result["status"] == "SUCCESS"
    assert outputs["grasp"]["grasp"]["strategy"] in ("side", "top_down")
    assert "pose" in outputs["localization"]
    assert outputs["localization"]["target"]["label"] == "cup"
    x1, y1, x2, y2 = outputs["localization"]["target"]["bbox"]
    assert x1 < 297 < x2 and y1 < 160 < y2  # the cup, not the saucer or the table
