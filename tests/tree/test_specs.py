"""YAML tree specs: validation that names the key and file, and end-to-end runs."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.config import load_config
from vlaskills.failures import ConfigError, FailureCode
from vlaskills.runtime import Perception
from vlaskills.tree import load_spec, run_tree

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


@pytest.mark.model
def test_grasp_tree_end_to_end_on_the_middlebury_frame(model_store, motorcycle):
    perception = Perception(load_config(overrides=["grasp.max_opening=1.0"]), models=model_store)
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, motorcycle, "table")
    assert outcome.status == "SUCCESS", outcome.failure
    grasp = outcome.outputs["grasp"]
    assert grasp.pose.frame_id == motorcycle.frame_id and 1.0 < grasp.pose.position[2] < 5.0
    assert grasp.width <= 1.0
    feedback = dict(outcome.feedback)
    assert feedback["find"].startswith("LOW_CONFIDENCE")  # the strict attempt failed ...
    assert feedback["find relaxed"].startswith("found Table")  # ... and the retry found it


@pytest.mark.model
def test_impossible_query_surfaces_the_leafs_not_found_at_the_root(model_store, motorcycle):
    perception = Perception(models=model_store)
    outcome = run_tree(load_spec(TREES / "grasp_object.yaml"), perception, motorcycle, "laptop")
    assert outcome.status == "FAILURE"
    assert outcome.failure.code is FailureCode.NOT_FOUND
    assert outcome.failure.evidence["leaf"] == "find relaxed"
    assert outcome.failure.evidence["candidates"]


@pytest.mark.model
def test_tree_cli_run_and_show(samples):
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
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "tree",
            "run",
            spec,
            "--image",
            str(samples / "motorcycle.png"),
            "--depth",
            str(samples / "motorcycle_depth.png"),
            "--intrinsics",
            (samples / "intrinsics.txt").read_text(),
            "--query",
            "table",
            "--set",
            "grasp.max_opening=1.0",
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
    assert outputs["grasp"]["strategy"] in ("side", "top_down")
    assert "pose" in outputs["localization"]
    assert outputs["localization"]["target"]["label"] == "Table"
