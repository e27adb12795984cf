"""The grounding oracle: expected answers from ground truth alone, near ties left out."""

import numpy as np
import pytest

from vlaskills.eval.cases import Category, ObjectTruth, PoseTruth, QueryCase
from vlaskills.eval.queries import generate_queries, narrowest_width

CATEGORIES = (Category("cup"), Category("bottle"), Category("box"), Category("apple"))
UPRIGHT = (0.7071068, 0.0, 0.0, -0.7071068)  # local z → camera -y (up)


def _obj(i, label, u, z, colour="red", shape="cylinder", dims=(0.07, 0.07, 0.1)):
    pose = PoseTruth(shape, (0.0, 0.0, z), UPRIGHT, dims, (0.0, 0.0, z - 0.03))
    return ObjectTruth(i, label, (u - 20, 100, u + 20, 200), None, colour, pose, 0.0)


def _answers(objects, budget=200):
    cases = generate_queries(objects, CATEGORIES, np.random.default_rng(0), budget)
    return {(c.query, c.skill): c for c in cases}


def test_unique_duplicate_and_absent_nouns():
    answers = _answers(
        [_obj(1, "cup", 100, 1.0), _obj(2, "cup", 300, 1.2), _obj(3, "bottle", 500, 0.9, "blue")]
    )
    assert answers[("the cup", "find_object")].failures == ("AMBIGUOUS",)
    assert answers[("any cup", "find_object")].targets == (1, 2)
    assert answers[("the bottle", "find_object")].targets == (3,)
    assert answers[("the apple", "find_object")].failures == ("NOT_FOUND",)
    assert answers[("the blue bottle", "find_object")].targets == (3,)
    assert answers[("the red cup", "find_object")].failures == ("AMBIGUOUS",)
    absent = [c for c in answers.values() if c.kind == "absent_colour" and "bottle" in c.query]
    assert absent and all(c.failures == ("NOT_FOUND",) for c in absent)


def test_relations_follow_the_image_and_the_depths():
    objects = [
        _obj(1, "cup", 100, 1.0),
        _obj(2, "cup", 300, 1.3, "green"),
        _obj(3, "bottle", 200, 1.15, "blue"),
    ]
    answers = _answers(objects)
    assert answers[("the cup left of the bottle", "find_object")].targets == (1,)
    assert answers[("the cup right of the bottle", "find_object")].targets == (2,)
    assert answers[("the cup behind the bottle", "find_object")].targets == (2,)
    assert answers[("the cup in front of the bottle", "find_object")].targets == (1,)
    assert answers[("the nearest cup", "find_object")].targets == (1,)
    assert answers[("the farthest cup", "find_object")].targets == (2,)
    assert answers[("the rightmost cup", "find_object")].targets == (2,)
    assert answers[("the cup on the left", "find_object")].targets == (1,)
    # "the cup" is not one object, so nothing is asked relative to it
    assert not [q for q, _ in answers if q.startswith("the bottle ") and q.endswith(" the cup")]


@pytest.mark.parametrize(
    ("u_second", "z_second", "skipped"),
    [
        (110, 1.3, {"the leftmost cup", "the rightmost cup", "the cup on the left"}),  # 10 px apart
        (300, 1.03, {"the nearest cup", "the farthest cup"}),  # 3 cm apart
    ],
)
def test_near_ties_are_not_asked(u_second, z_second, skipped):
    answers = _answers([_obj(1, "cup", 100, 1.0), _obj(2, "cup", u_second, z_second, "green")])
    asked = {q for q, _ in answers}
    assert not skipped & asked


def test_colour_queries_need_every_candidate_colour_confirmed():
    answers = _answers([_obj(1, "cup", 100, 1.0), _obj(2, "cup", 300, 1.2, colour=None)])
    assert not [c for c in answers.values() if c.kind in ("colour", "absent_colour", "relation")]


@pytest.mark.parametrize(
    ("shape", "dims", "expected"),
    [
        ("cylinder", (0.06, 0.06, 0.2), ("target", 0.06)),  # a bottle fits the 8.5 cm gripper
        ("cylinder", (0.09, 0.09, 0.1), ("GRASP_INFEASIBLE", 0.09)),  # a wide cup does not
        ("cylinder", (0.072, 0.072, 0.1), (None, 0.072)),  # 7.2 cm: too close to call
        ("box", (0.2, 0.1, 0.05), ("target", 0.05)),  # its 5 cm side across
        ("box", (0.2, 0.05, 0.15), ("GRASP_INFEASIBLE", 0.15)),  # 15 cm at its narrowest
    ],
)
def test_grasp_expectations_use_the_narrowest_horizontal_width(shape, dims, expected):
    identity = (0.0, 0.0, 0.0, 1.0)  # local z → camera z; up is -y: box edges 0 and 2 horizontal
    obj = ObjectTruth(
        1, "box", (0, 0, 50, 50), None, "red", PoseTruth(shape, (0, 0, 1), identity, dims)
    )
    up = np.array([0.0, -1.0, 0.0])
    code, width = expected
    horizontal = width if shape == "cylinder" else min(dims[0], dims[2])
    assert narrowest_width(obj, up) == pytest.approx(horizontal, abs=1e-3)
    grasps = [
        c
        for c in generate_queries([obj], CATEGORIES, np.random.default_rng(0), 50, up)
        if c.kind == "grasp"
    ]
    if code is None:
        assert not grasps
    elif code == "target":
        assert grasps[0].targets == (1,) and grasps[0].skill == "propose_grasp"
    else:
        assert grasps[0].failures == (code,)


def test_budget_spreads_over_kinds_and_queries_are_unique():
    objects = [
        _obj(i, lab, 80 * i, 0.8 + 0.1 * i, col)
        for i, (lab, col) in enumerate(
            [
                ("cup", "red"),
                ("cup", "green"),
                ("bottle", "blue"),
                ("box", "gray"),
                ("apple", "red"),
            ],
            1,
        )
    ]
    cases = generate_queries(objects, CATEGORIES, np.random.default_rng(3), 10)
    assert len(cases) == 10
    assert len({(c.query, c.skill) for c in cases}) == 10
    assert len({c.kind for c in cases}) >= 6
    assert all(isinstance(c, QueryCase) for c in cases)
