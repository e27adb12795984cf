"""The Python API's misuse is the project's own error, saying what it expected and what came
(issue 11, item 15): never a bare TypeError/AttributeError from deep inside a skill."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlaskills.failures import FailureCode, InputError, SkillFailure
from vlaskills.skills.registry import run_skill
from vlaskills.types import CameraIntrinsics


@pytest.mark.parametrize(
    ("call", "expected", "got"),
    [
        (lambda p, f: run_skill("find_object", p, f, None), "args: expected a mapping", "got None"),
        (lambda p, f: run_skill("find_object", p, f, ["cup"]), "args: expected a mapping", "list"),
        (lambda p, f: run_skill("find_object", p, f, "cup"), "args: expected a mapping", "str"),
        (
            lambda p, f: run_skill("find_object", p, None, {"query": "cup"}),
            "frame: expected",
            "None",
        ),
        (lambda p, f: run_skill("find_object", p, f.rgb, {"query": "cup"}), "Frame", "ndarray"),
        (lambda p, f: run_skill("find_object", None, f, {"query": "cup"}), "Perception", "None"),
        (lambda p, f: run_skill(None, p, f, {"query": "cup"}), "unknown skill", "known:"),
        (lambda p, f: run_skill("os.system", p, f, {"query": "cup"}), "unknown skill", "known:"),
        (
            lambda p, f: run_skill("find_object", p, f, {"query": "cup"}, context="fast"),
            "context: expected",
            "str",
        ),
        (lambda p, f: run_skill("find_object", p, f, {"query": 3}), "query", "expected a string"),
        (lambda p, f: run_skill("find_object", p, f, {}), "missing argument", "query"),
        (
            lambda p, f: run_skill("verify_object", p, f, {"description": "red cup " * 5000}),
            "39999 characters",  # stripped
            "at most 300",
        ),
    ],
)
def test_misuse_raises_input_error_saying_what_was_expected(
    perception, coffee, call, expected, got
):
    with pytest.raises(InputError) as info:
        call(perception, coffee)
    assert expected in info.value.message and got in info.value.message
    assert info.value.code is FailureCode.INVALID_INPUT


def test_a_40000_character_query_is_refused(perception, coffee):
    outcome = run_skill("find_object", perception, coffee, {"query": "cup " * 10_000})
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.INVALID_INPUT
    assert "at most 300" in outcome.message


@pytest.mark.parametrize("opening", [math.inf, -1.0, math.nan, 11.0])
def test_grasp_max_opening_out_of_the_config_range_is_refused(perception, motorcycle, opening):
    """Used to escape as a ValueError (an internal error) or a '-100 cm' gripper."""
    with pytest.raises(InputError, match="max_opening': expected 0"):
        run_skill(
            "propose_grasp", perception, motorcycle, {"query": "table", "max_opening": opening}
        )


@pytest.mark.parametrize(
    ("args", "name", "got"),
    [
        (("1", 500.0, 320.0, 240.0, 640, 480), "fx", "'1' (str)"),
        ((500.0, None, 320.0, 240.0, 640, 480), "fy", "None (NoneType)"),
        ((500.0, 500.0, [320.0], 240.0, 640, 480), "cx", "(list)"),
        ((True, 500.0, 320.0, 240.0, 640, 480), "fx", "True (bool)"),
        ((500.0, 500.0, 320.0, 240.0, 640.0, 480), "width", "640.0 (float)"),
        ((500.0, 500.0, 320.0, 240.0, 640, "480"), "height", "'480' (str)"),
        ((-5.0, 500.0, 320.0, 240.0, 640, 480), "fx", "-5.0"),
    ],
)
def test_camera_intrinsics_type_errors_say_expected_and_got(args, name, got):
    with pytest.raises(ValueError, match=rf"^{name}: expected .*, got ") as info:
        CameraIntrinsics(*args)
    assert got in str(info.value)


def test_camera_intrinsics_accept_numpy_numbers_as_plain_ones():
    k = CameraIntrinsics(np.float32(500), 500, np.float64(320.5), 240, np.int64(640), 480)
    assert (k.fx, k.cx, k.width) == (500.0, 320.5, 640)
    assert type(k.fx) is float and type(k.width) is int
