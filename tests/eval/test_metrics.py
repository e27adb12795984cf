"""Metrics: symmetric orientation errors, outcome classes, detection matching, grasp checks."""

import numpy as np
import pytest

from vlaskills.eval.cases import ObjectTruth, PoseTruth, QueryCase
from vlaskills.eval.metrics import (
    axis_error_deg,
    box_symmetries,
    check_grasp,
    classify,
    match_detections,
    principal_axis,
    rotation_error_deg,
    truth_for_box,
)
from vlaskills.perception.geometry import rotation_to_quaternion


def _rz(degrees):
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _rx(degrees):
    a = np.radians(degrees)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _truth(shape, rotation, dims=(0.3, 0.2, 0.1), position=(0.0, 0.0, 1.0)):
    return PoseTruth(shape, position, rotation_to_quaternion(rotation), dims)


@pytest.mark.parametrize(
    ("dims", "count"), [((0.3, 0.2, 0.1), 4), ((0.2, 0.2, 0.1), 8), ((0.2, 0.21, 0.2), 24)]
)
def test_box_symmetry_groups(dims, count):
    group = box_symmetries(sorted(dims, reverse=True))
    assert len(group) == count
    assert all(np.allclose(g.T @ g, np.eye(3)) and np.isclose(np.linalg.det(g), 1) for g in group)


def test_box_rotation_error_ignores_symmetries_only():
    truth_rot = _rz(20) @ _rx(10)
    truth = _truth("box", truth_rot)
    assert rotation_error_deg(truth_rot, truth) == pytest.approx(0, abs=1e-4)
    flipped = truth_rot @ np.diag([-1.0, -1.0, 1.0])  # a half turn: the same box
    assert rotation_error_deg(flipped, truth) == pytest.approx(0, abs=1e-4)
    assert rotation_error_deg(truth_rot @ _rz(90), truth) == pytest.approx(90, abs=1e-4)
    assert rotation_error_deg(truth_rot @ _rz(7), truth) == pytest.approx(7, abs=1e-4)
    cube = _truth("box", truth_rot, (0.2, 0.2, 0.2))
    assert rotation_error_deg(truth_rot @ _rz(90), cube) == pytest.approx(0, abs=1e-4)
    # edges stored in any order: the frame is matched longest edge first
    shuffled = _truth("box", truth_rot[:, [2, 0, 1]], (0.1, 0.3, 0.2))
    assert rotation_error_deg(truth_rot, shuffled) == pytest.approx(0, abs=1e-4)


def test_cylinder_error_is_axis_only_and_sign_free():
    axis_z = np.eye(3)
    bottle = _truth("cylinder", axis_z, (0.06, 0.06, 0.25))
    estimate = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])  # major = -z, spun
    assert rotation_error_deg(estimate, bottle) == pytest.approx(0, abs=1e-9)
    assert rotation_error_deg(_rx(90) @ estimate, bottle) == pytest.approx(90, abs=1e-9)
    cup = _truth("cylinder", axis_z, (0.09, 0.09, 0.1))  # squat: its axis is not the major
    assert rotation_error_deg(estimate, cup) is None and principal_axis(cup) is None
    assert rotation_error_deg(estimate, _truth("sphere", axis_z, (0.08,) * 3)) is None
    assert axis_error_deg([1, 0, 0], [-1, 0.0, 0]) == 0
    assert axis_error_deg([1, 1, 0], [1, 0, 0]) == pytest.approx(45)


def _obj(i, box):
    return ObjectTruth(i, "cup", box)


@pytest.mark.parametrize(
    ("case", "failure", "target", "outcome"),
    [
        (QueryCase("q", targets=(1,)), None, 1, "correct_target"),
        (QueryCase("q", targets=(1, 2)), None, 2, "correct_target"),
        (QueryCase("q", targets=(1,)), None, 2, "wrong_target"),
        (QueryCase("q", targets=(1,)), None, None, "wrong_target"),
        (QueryCase("q", failures=("NOT_FOUND",)), "NOT_FOUND", None, "correct_failure"),
        (QueryCase("q", failures=("NOT_FOUND",)), "AMBIGUOUS", None, "wrong_failure"),
        (QueryCase("q", failures=("NOT_FOUND",)), None, 1, "wrong_target"),
        (QueryCase("q", targets=(1,)), "DEPTH_INVALID", None, "spurious_failure"),
    ],
)
def test_outcome_classes(case, failure, target, outcome):
    objects = {1: _obj(1, (0, 0, 10, 10)), 2: _obj(2, (20, 0, 30, 10))}
    assert classify(case, failure, objects.get(target)) == outcome


def test_truth_for_box_and_detection_matching():
    objects = [
        _obj(1, (0, 0, 100, 100)),
        _obj(2, (200, 0, 300, 100)),
        ObjectTruth(3, "cat", (0, 200, 50, 250)),
    ]
    assert truth_for_box((5, 5, 100, 100), objects).id == 1
    assert truth_for_box((150, 150, 160, 160), objects) is None
    xyxy = np.array(
        [[0, 0, 95, 100], [2, 0, 100, 98], [200, 0, 300, 100], [0, 200, 50, 250]], float
    )
    scores = np.array([0.9, 0.8, 0.7, 0.95])
    labels = ["Mug", "Mug", "Bottle", "Dog"]
    match = match_detections(
        xyxy, scores, labels, objects, {"cup": {"Mug", "Coffee cup"}, "cat": {"Cat"}}
    )
    assert match.true_positives == ((0, 1),)  # the duplicate and the wrong classes are false
    assert sorted(match.false_positives) == [1, 2, 3]
    assert sorted(match.missed) == [2, 3]


@pytest.mark.parametrize(
    ("position", "closing", "opening", "inside", "width_ok"),
    [
        ((0.0, 0.0, 1.0), (1, 0, 0), 0.07, True, True),  # centre, across the 6 cm diameter
        ((0.0, 0.0, 1.0), (0, 0, 1), 0.07, True, False),  # closing along the 25 cm axis
        ((0.0, 0.0, 1.0), (1, 0, 0), 0.05, True, False),  # opened narrower than the bottle
        ((0.1, 0.0, 1.0), (1, 0, 0), 0.07, False, True),  # 10 cm off the axis: in the air
        ((0.0, 0.0, 1.0), (1, 0, 0), 0.09, True, False),  # wider than the gripper opens
    ],
)
def test_grasp_checks(position, closing, opening, inside, width_ok):
    bottle = _truth("cylinder", np.eye(3), (0.06, 0.06, 0.25))
    check = check_grasp(position, closing, opening, bottle, max_opening=0.085)
    assert (check.inside, check.width_ok) == (inside, width_ok)
    assert check.valid == (inside and width_ok)
