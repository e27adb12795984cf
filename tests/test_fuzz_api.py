"""Property-based fuzzing of the Python API and the MCP service in-process (issue 11):
``run_skill`` and ``SkillService.call`` on real photos with generated skills, arguments,
queries, boxes and per-call overrides (MCP ``set``).

The contract, for every generated call:

- it returns a result (FindResult, Localization, VerifiedObject, GraspPlan) or a
  structured SkillFailure, or raises the project's InputError / ConfigError: never
  another exception (TypeError, AttributeError, a bare ValueError ...);
- never BACKEND_ERROR (an "internal error"): generated input is bad input or good
  input, and neither is a bug's answer; a catch-all does not count as a fix;
- the outcome renders as the DESIGN.md JSON envelope (``json.dumps``; envelopes that
  hold NaN or infinities are counted in the totals).

About 300 API cases, 100 MCP calls and 400 override lists in about a minute on two
cores: each call is well-formed but for zero to two mutations (a nasty text, a value of
another type, a bad box or opening, an unknown or a missing argument) and, in a third of them,
per-call overrides (thresholds and role backends, in and out of range; for MCP also
keys outside the per-call list). An MCP call answers a payload (never BACKEND_ERROR)
or an INVALID_INPUT error (-32602 at the protocol edge).

``VLASKILLS_FUZZ_SCALE=10`` runs ten times more; ``VLASKILLS_FUZZ_SEED`` fixes the seed
(the run prints it with the totals).
"""

from __future__ import annotations

import collections
import json
import math
import os
import time
from typing import Any

import pytest

pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from vlaskills.config import Config, override_config, to_mapping
from vlaskills.failures import ConfigError, FailureCode, InputError, SkillFailure
from vlaskills.jsonio import envelope
from vlaskills.overrides import PER_CALL_PREFIXES
from vlaskills.skills.registry import SKILLS, run_skill

pytestmark = [pytest.mark.slow, pytest.mark.model]

SCALE = max(1, int(os.environ.get("VLASKILLS_FUZZ_SCALE", "1")))
SEED = int(os.environ.get("VLASKILLS_FUZZ_SEED", str(int(time.time()) % 100_000)))
EXAMPLES = 300 * SCALE

TOTALS: collections.Counter[str] = collections.Counter()

# --- strategies --------------------------------------------------------------------------

WORDS = [
    "cup", "mug", "the red cup", "coffee cup", "blue giraffe", "table", "the largest table",
    "motorcycle", "bicycle", "a cat", "the", "any", "red", "the cup left of the saucer",
    "spoon on the plate", "ceramic mug", "footwear", "person", "box", "the motorcycle",
    "the red motorcycle", "motorbike",
]  # fmt: skip
NASTY = [
    "", " ", "\x00", "\x01\x02\x03", "cup\x00mug", "🍵", "ｃｕｐ", "cup\n" * 3, "'; DROP TABLE",
    "%s%s%n", "../../etc/passwd", "x" * 301, "cup " * 100, "\u202ered cup",
]  # fmt: skip
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e300, 1e308, -1e308, 2.0]),
)
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**20), 10**20), floats, st.text(max_size=40)
)
texts = st.one_of(
    st.sampled_from(WORDS),
    st.sampled_from(NASTY),
    st.text(max_size=60),
    st.builds(lambda a, b: f"{a} {b}", st.sampled_from(WORDS), st.text(max_size=20)),
)
boxes = st.one_of(
    st.lists(floats, min_size=0, max_size=6),
    st.tuples(
        st.floats(-50, 700), st.floats(-50, 600), st.floats(-50, 700), st.floats(-50, 600)
    ).map(list),
    st.sampled_from([[178, 18, 418, 305], [0, 0, 10, 10], [0, 0, 1e300, 1e300], [5, 5, 1, 1]]),
)
values = st.one_of(
    scalars,
    texts,
    boxes,
    st.lists(scalars, max_size=3),
    st.dictionaries(st.text(max_size=8), scalars, max_size=2),
)


def _config_keys() -> list[str]:
    out = []

    def walk(data: Any, prefix: str) -> None:
        for key, value in data.items():
            if isinstance(value, dict):
                walk(value, f"{prefix}{key}.")
            else:
                out.append(f"{prefix}{key}")

    walk(to_mapping(Config()), "")
    return [k for k in out if k.startswith(PER_CALL_PREFIXES)]


PER_CALL_KEYS = _config_keys()
BACKENDS = {
    "segmenter": ["box", "depth", "grabcut", "u2netp", "bogus"],
    "verifier": ["color", "bogus"],
    "detector": ["fusion", "mobilenet_ssd", "bogus"],
}
GOOD_VALUES = {
    "detection.score_threshold": ["0.1", "0.3", "0.9"],
    "detection.nms_iou": ["0.3", "1"],
    "detection.max_detections": ["1", "5"],
    "pose.max_points": ["1", "500"],
    "pose.min_points": ["1", "5000"],
    "segmentation.fallback": ["grabcut", "depth"],
    "grasp.max_opening": ["0.01", "0.2"],
}
bad_values = st.one_of(
    st.sampled_from(["0", "-1", ".nan", ".inf", "2.0", "1e9", "[1, 2]", "x", "", "{a: 1}"]),
    floats.map(repr),
    st.integers(-5, 100_000).map(str),
)


@st.composite
def override(draw: Any) -> str:
    if draw(st.integers(0, 3)) == 0:
        role = draw(st.sampled_from(sorted(BACKENDS)))
        return f"{role}.backend={draw(st.sampled_from(BACKENDS[role]))}"
    key = draw(st.sampled_from(PER_CALL_KEYS))
    good = GOOD_VALUES.get(key)
    if good and draw(st.integers(0, 2)):
        return f"{key}={draw(st.sampled_from(good))}"
    return f"{key}={draw(bad_values)}"


overrides = st.one_of(st.just([]), st.just([]), st.lists(override(), min_size=1, max_size=2))


def _template(name: str, draw: Any) -> dict[str, Any]:
    """A well-formed call of ``name`` (the starting point of a mutation)."""
    word = draw(st.sampled_from(WORDS))
    if SKILLS[name].needs_depth and draw(st.booleans()):
        word = draw(st.sampled_from(["motorcycle", "the motorcycle", "motorbike"]))  # in view
    if name == "verify_object":
        args: dict[str, Any] = {"description": word}
        if draw(st.booleans()):
            args["box"] = draw(st.sampled_from([[178, 18, 418, 305], [100, 100, 300, 300]]))
        return args
    if name == "propose_grasp" and draw(st.booleans()):
        return {"query": word, "max_opening": draw(st.sampled_from([0.0, 0.05, 1.0]))}
    return {"query": word}


@st.composite
def calls(draw: Any) -> tuple[str, dict[str, Any]]:
    """A skill call: well-formed, or well-formed but for one or two mutations."""
    if draw(st.integers(0, 9)) == 0:
        name = draw(st.sampled_from(["os.system", "", "find", "FIND_OBJECT"]))
    else:
        name = draw(st.sampled_from(sorted(SKILLS)))
    args = _template(name if name in SKILLS else "find_object", draw)
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2]))):
        action = draw(st.sampled_from(["text", "value", "box", "opening", "extra", "drop"]))
        if action == "text":
            args[draw(st.sampled_from(["query", "description"]))] = draw(texts)
        elif action == "value":
            args[draw(st.sampled_from(sorted(args) or ["query"]))] = draw(values)
        elif action == "box":
            args["box"] = draw(boxes)
        elif action == "opening":
            args["max_opening"] = draw(st.one_of(floats, scalars))
        elif action == "extra":
            args[draw(st.text(max_size=12))] = draw(values)
        elif args:
            args.pop(draw(st.sampled_from(sorted(args))))
    return name, args


# --- the property ------------------------------------------------------------------------

_derived: dict[tuple[str, ...], Any] = {}


def _perception_for(perception: Any, items: list[str]) -> Any:
    key = tuple(items)
    if key not in _derived:
        _derived[key] = perception.derive(override_config(perception.config, items))
    return _derived[key]


def _record(kind: str) -> None:
    TOTALS["cases"] += 1
    TOTALS[kind] += 1


@pytest.fixture(scope="module", autouse=True)
def _print_totals(fuzz_tally: Any):
    """The module's totals go to the run's fuzz summary (tests/conftest.py prints it)."""
    start = time.perf_counter()
    yield
    elapsed = time.perf_counter() - start
    for kind, count in TOTALS.items():
        if kind == "cases" or kind.startswith("envelopes"):
            continue
        face = (
            "MCP service (in-process)"
            if kind.startswith("mcp")
            else "overrides (in-process)"
            if kind.startswith("overrides")
            else "Python API"
        )
        for _ in range(count):
            fuzz_tally.record(face, kind)
    fuzz_tally.timed("Python API", elapsed, SEED)
    if TOTALS["envelopes holding NaN/inf"]:
        fuzz_tally.record("notes", "API envelopes holding NaN/inf")


@seed(SEED)
@settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=False,
    database=None,
    suppress_health_check=[
        HealthCheck.too_slow,
        HealthCheck.function_scoped_fixture,
        HealthCheck.data_too_large,
        HealthCheck.filter_too_much,
    ],
)
@given(call=calls(), items=overrides, pick=st.integers(0, 3))
def test_run_skill_answers_structurally_on_generated_input(
    perception, coffee, motorcycle, call, items, pick
):
    name, args = call
    # the RGB-D Middlebury frame mostly for the 3D skills; the coffee photo has no depth
    needs_depth = name in SKILLS and SKILLS[name].needs_depth
    frame = motorcycle if (pick > 0 if needs_depth else pick == 0) else coffee
    try:
        runtime = _perception_for(perception, items)
        outcome = run_skill(name, runtime, frame, args)
    except (InputError, ConfigError) as exc:
        assert exc.code is FailureCode.INVALID_INPUT, exc
        assert exc.message and len(exc.message) < 2_000, "long values are never echoed"
        _record(f"raised {type(exc).__name__}")
        return
    if isinstance(outcome, SkillFailure):
        assert outcome.code is not FailureCode.BACKEND_ERROR, (name, args, items, outcome)
        assert outcome.message and len(outcome.message) < 2_000
        _record(f"failure {outcome.code.value}")
    else:
        _record(f"ok {name}")
    payload = envelope(name, outcome)
    text = json.dumps(payload, default=_plain)
    assert json.loads(text)["ok"] is (not isinstance(outcome, SkillFailure))
    if "NaN" in text or "Infinity" in text:  # the MCP face maps these to null; noted here
        TOTALS["envelopes holding NaN/inf"] += 1


def _plain(value: Any) -> Any:
    """numpy scalars as plain numbers; anything else in an envelope is a contract breach."""
    number = float(value)
    return number if math.isfinite(number) else None


# --- the MCP service in-process: `set` and arguments as a planner might send them ------

MCP_EXAMPLES = 100 * SCALE


@st.composite
def mcp_calls(draw: Any) -> tuple[str, dict[str, Any]]:
    name, args = draw(calls())
    if draw(st.booleans()):
        args["set"] = draw(
            st.one_of(
                st.lists(override(), min_size=1, max_size=3),
                st.lists(st.sampled_from(NOT_PER_CALL), min_size=1, max_size=2),
                values,
            )
        )
    return name, args


NOT_PER_CALL = [
    "detector.mobilenet_ssd.model=/etc/passwd",
    "detector.fusion.threads=100000",
    "model_cache=/tmp",
    "frames.camera_rotation=[0, 0, 0, 0]",
    "frames.base_frame=world",
    "zoom.grid=100",
    "detection",
    "=1",
]


@seed(SEED)
@settings(
    max_examples=MCP_EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(call=mcp_calls())
def test_mcp_service_answers_structurally_on_generated_calls(perception, samples, call):
    from vlaskills.mcp.service import SkillService, ToolCallError

    name, args = call
    service = _services.setdefault("coffee", SkillService(perception, image_root=samples))
    args = {**args, "image": str(samples / "coffee.png")}
    try:
        payload = service.call(name, service.check(name, args))
    except ToolCallError as exc:
        assert exc.code is FailureCode.INVALID_INPUT, exc.message
        assert len(exc.message) < 2_000, "long values are never echoed"
        _record("mcp error -32602")
        return
    assert payload["ok"] is ("result" in payload)
    if not payload["ok"]:
        assert payload["failure"]["code"] != "BACKEND_ERROR", (name, args, payload)
        _record(f"mcp failure {payload['failure']['code']}")
    else:
        _record(f"mcp ok {name}")
    json.dumps(payload, allow_nan=False)  # the MCP face maps NaN to null


_services: dict[str, Any] = {}


# --- overrides as every face parses them (CLI --set, MCP set, ROS goal overrides) -----

OVERRIDE_EXAMPLES = 400 * SCALE

any_override = st.one_of(
    override(),
    override(),
    override(),
    st.sampled_from(NOT_PER_CALL),
    st.builds(lambda k, v: f"{k}={v}", st.text(max_size=30), st.text(max_size=30)),
    st.text(max_size=60),
    st.builds(lambda k: f"{k}={'9' * 5000}", st.sampled_from(PER_CALL_KEYS)),
)


@seed(SEED)
@settings(max_examples=OVERRIDE_EXAMPLES, deadline=None, database=None)
@given(items=st.lists(any_override, max_size=4))
def test_generated_overrides_are_accepted_in_range_or_refused_as_invalid_input(items):
    """override_config and the per-call allow-list answer a Config or INVALID_INPUT, with
    a short message; an accepted threshold lies in its documented range."""
    from vlaskills.overrides import check_call_overrides

    try:
        check_call_overrides(items, "set")
        config = override_config(Config(), items)
    except (InputError, ConfigError) as exc:
        assert exc.code is FailureCode.INVALID_INPUT, exc
        assert exc.message and len(exc.message) < 2_000, "long values are never echoed"
        _record("overrides refused")
        return
    d = config.detection
    assert 0 <= d.score_threshold <= 1 and 0 <= d.nms_iou <= 1, items
    assert d.max_detections >= 1, items
    assert config.pose.max_points >= 1 and config.grasp.max_opening > 0, items
    _record("overrides accepted")
