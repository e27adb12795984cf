"""Behaviour lifecycle: non-blocking ticks, interruption cancels, isolated blackboards."""

from __future__ import annotations

import threading
import time

import numpy as np
import py_trees
import pytest
from py_trees.common import Status

from vlaskills import Detections, hookimpl
from vlaskills.config import load_config
from vlaskills.failures import FailureCode
from vlaskills.plugins import Registry
from vlaskills.runtime import Perception
from vlaskills.tree import FindObject, grasp_pipeline, run_tree
from vlaskills.types import Frame


class SlowDetector:
    """A real (if simple) detector that takes its time: the box of the brightest quarter."""

    vocabulary = ("thing",)
    started = threading.Event()
    release = threading.Event()

    def __init__(self, params, models):
        pass

    def load(self):
        pass

    def detect(self, rgb, *, prompts=None, timings=None):
        SlowDetector.started.set()
        SlowDetector.release.wait(timeout=10)
        h, w = rgb.shape[:2]
        quarters = [(0, 0), (w // 2, 0), (0, h // 2), (w // 2, h // 2)]
        x, y = max(quarters, key=lambda q: rgb[q[1] : q[1] + h // 2, q[0] : q[0] + w // 2].mean())
        return Detections(np.array([[x, y, x + w // 2, y + h // 2]]), np.array([0.9]), ("thing",))


class SlowPlugin:
    @hookimpl
    def register_detectors(self, register):
        register("slow", SlowDetector)


@pytest.fixture
def slow(model_store):
    SlowDetector.started.clear()
    SlowDetector.release.clear()
    registry = Registry.discover(entry_points=False, extra=[SlowPlugin()])
    config = load_config(overrides=["detector.backend=slow", "segmenter.backend=box"])
    yield Perception(config, registry, model_store)
    SlowDetector.release.set()


def _frame(bright_corner: tuple[int, int]) -> Frame:
    rgb = np.full((100, 160, 3), 20, np.uint8)
    x, y = bright_corner
    rgb[y : y + 50, x : x + 80] = 230
    return Frame(rgb=rgb)


def _tree(leaf, frame, query="thing"):
    tree = py_trees.trees.BehaviourTree(leaf)
    board = py_trees.blackboard.Client(name="test", namespace=leaf.namespace)
    board.register_key(key="frame", access=py_trees.common.Access.WRITE)
    board.register_key(key="query", access=py_trees.common.Access.WRITE)
    board.frame, board.query = frame, query
    return tree


def test_running_while_inference_runs_then_success(slow):
    leaf = FindObject("find", "ns_success")
    tree = _tree(leaf, _frame((80, 50)))
    tree.setup(perception=slow)
    start = time.perf_counter()
    tree.tick()
    assert time.perf_counter() - start < 0.05  # the tick did not wait for the detector
    assert leaf.status == Status.RUNNING and leaf.feedback_message == "running"
    assert SlowDetector.started.wait(5)
    tree.tick()
    assert leaf.status == Status.RUNNING
    SlowDetector.release.set()
    for _ in range(500):
        tree.tick()
        if leaf.status != Status.RUNNING:
            break
        time.sleep(0.01)
    assert leaf.status == Status.SUCCESS
    target = leaf.board.target
    assert target.bbox == (80.0, 50.0, 160.0, 100.0)
    assert leaf.feedback_message == "found thing 0.90"


def test_interruption_cancels_the_work(slow):
    leaf = FindObject("find", "ns_cancel")
    tree = _tree(leaf, _frame((0, 0)))
    tree.setup(perception=slow)
    tree.tick()
    assert SlowDetector.started.wait(5)
    future = leaf._future
    tree.root.stop(Status.INVALID)  # what a parent does to a running child it abandons
    assert leaf.status == Status.INVALID and leaf.feedback_message == "cancelled"
    SlowDetector.release.set()
    outcome = future.result(timeout=5)
    # detection finished, but the skill stopped at the next stage: no segmentation ran
    assert outcome.code is FailureCode.CANCELLED and "before" in outcome.message


def test_two_trees_run_concurrently_without_sharing_state(slow):
    SlowDetector.release.set()
    a = FindObject("find", "ns_a")
    b = FindObject("find", "ns_b")
    trees = [_tree(a, _frame((0, 0))), _tree(b, _frame((80, 50)))]
    for tree in trees:
        tree.setup(perception=slow)
    for _ in range(500):
        for tree in trees:
            tree.tick()
        if a.status != Status.RUNNING and b.status != Status.RUNNING:
            break
        time.sleep(0.01)
    assert a.board.target.bbox == (0.0, 0.0, 80.0, 50.0)
    assert b.board.target.bbox == (80.0, 50.0, 160.0, 100.0)


def test_timeout_interrupts_and_reports(slow):
    root = FindObject("find", "ns_timeout")
    outcome = run_tree(root, slow, _frame((0, 0)), "thing", timeout_s=0.3, namespace="ns_timeout")
    assert outcome.status == "FAILURE" and outcome.failure.code is FailureCode.TIMEOUT
    assert outcome.failure.evidence["running"] == ["find"]


def test_a_missing_depth_fails_at_localize_with_the_leaf_named(model_store):
    perception = Perception(load_config(overrides=["segmenter.backend=box"]), models=model_store)
    from skimage import data

    root = grasp_pipeline("ns_nodepth", verify=False)
    outcome = run_tree(
        root, perception, Frame(rgb=data.coffee()), "coffee cup", namespace="ns_nodepth"
    )
    assert outcome.failure.code is FailureCode.NO_DEPTH
    assert outcome.failure.evidence["leaf"] == "localize"
    assert "target" in outcome.outputs and "localization" not in outcome.outputs


def test_setup_without_perception_is_an_error():
    tree = py_trees.trees.BehaviourTree(FindObject("find", "ns_setup"))
    with pytest.raises(Exception, match="needs perception"):
        tree.setup()


def test_runs_leave_no_blackboard_state_behind(slow):
    SlowDetector.release.set()
    before = len(py_trees.blackboard.Blackboard.storage)
    for i in range(3):
        run_tree(
            FindObject("find", f"ns_leak{i}"),
            slow,
            _frame((0, 0)),
            "thing",
            namespace=f"ns_leak{i}",
        )
    assert len(py_trees.blackboard.Blackboard.storage) == before
