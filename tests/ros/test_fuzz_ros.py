"""Property-based fuzzing of the ROS 2 node's actions (issue 11): generated goals sent to
the running ``vlaskills_node`` (the session's node on the Middlebury sample camera) over
DDS, all in one session.

Goals of every skill with generated queries and descriptions (nasty texts, 2,000
characters), ``overrides`` (in and outside their ranges, keys outside the per-call
allow-list, model paths), boxes (NaN, infinities, 1e300, the wrong length),
``max_opening``, ``timeout`` and ``fresh_frame``. For each goal:

- it ends SUCCEEDED or ABORTED with a structured result: ``result_json`` is the
  envelope, its ``ok`` is ``success``, its failure code is the message's;
- never BACKEND_ERROR, and a long value never comes back whole;
- afterwards the node is alive and a good goal still finds the motorcycle.

60 goals (``VLASKILLS_FUZZ_SCALE=10``: 600), ``VLASKILLS_FUZZ_SEED`` fixes the seed.
"""

from __future__ import annotations

import json
import time
from typing import Any

import pytest

pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from test_fuzz_api import NOT_PER_CALL, SCALE, SEED, WORDS, floats, override, texts

pytestmark = [pytest.mark.slow, pytest.mark.model]

EXAMPLES = 60 * SCALE
SUCCEEDED, ABORTED = 4, 6
LONG = 1_000
FACE = "ROS 2 goals (one node)"
SKILL_NAMES = ["find_object", "localize_pose", "verify_object", "propose_grasp", "ground_query"]


def _clean(text: str) -> str:
    """A ROS string carries no NUL (the client would truncate it) and no lone surrogate."""
    return "".join(c for c in text if c != "\x00" and not 0xD800 <= ord(c) <= 0xDFFF)


good_texts = st.sampled_from(["the motorcycle", "motorcycle", "bicycle", "the red motorcycle"])
ros_texts = st.one_of(
    good_texts,
    good_texts,
    st.sampled_from(WORDS),
    texts,
    st.just("motorcycle " * 200),
).map(_clean)
goal_overrides = st.one_of(
    st.just([]),
    st.just([]),
    st.just([]),
    st.just([]),
    st.lists(override(), min_size=1, max_size=1),
    st.lists(st.one_of(override(), st.sampled_from(NOT_PER_CALL)), min_size=1, max_size=3),
    st.lists(st.text(max_size=40).map(_clean), min_size=1, max_size=2),
    st.just([f"detection.score_threshold={'9' * 5000}"]),
)
goal_boxes = st.one_of(
    st.just([]),
    st.just([93.0, 15.0, 589.0, 432.0]),
    st.lists(floats, max_size=6),
    st.just([0.0, 0.0, 1e300, 1e300]),
)


@st.composite
def goals(draw: Any) -> tuple[str, dict[str, Any]]:
    skill = draw(st.sampled_from(SKILL_NAMES))
    fields: dict[str, Any] = {"overrides": draw(goal_overrides)}
    if skill == "verify_object":
        fields["description"] = draw(ros_texts)
        if draw(st.booleans()):
            fields["query"] = draw(ros_texts)
        fields["box"] = draw(goal_boxes)
    else:
        fields["query"] = draw(ros_texts)
    if skill == "propose_grasp":
        fields["max_opening"] = draw(st.one_of(st.just(0.0), st.just(0.08), floats))
    fields["fresh_frame"] = draw(st.booleans())
    fields["timeout"] = draw(
        st.one_of(st.just(0.0), st.just(5.0), st.sampled_from([-1.0, float("nan"), 1e300]))
    )
    return skill, fields


def _long_values(fields: dict[str, Any]) -> list[str]:
    out = []
    for value in fields.values():
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str) and len(v) >= LONG:
                out.append(v[:LONG])
    return out


def _good_goal(ros_client: Any) -> None:
    status, result, _ = ros_client.run_goal(
        "find_object", ros_client.goal("find_object", query="the motorcycle"), timeout=120
    )
    assert status == SUCCEEDED and result.target.label == "motorcycle", result.failure.message


def test_generated_goals_get_structured_results_and_the_node_keeps_serving(
    ros_client, skill_node, fuzz_tally
):
    start = time.perf_counter()
    _good_goal(ros_client)

    @seed(SEED)
    @settings(
        max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck)
    )
    @given(goal=goals())
    def case(goal: tuple[str, dict[str, Any]]) -> None:
        skill, fields = goal
        shown = json.dumps(fields, default=repr)[:400]
        message = ros_client.goal(skill, **fields)
        status, result, _ = ros_client.run_goal(skill, message, timeout=120)
        assert status in (SUCCEEDED, ABORTED), (skill, shown, status)
        envelope = json.loads(result.result_json)
        assert envelope["ok"] is bool(result.success) is (status == SUCCEEDED), (skill, shown)
        for value in _long_values(fields):
            assert value not in result.result_json, f"a long value was echoed: {shown}"
        if envelope["ok"]:
            fuzz_tally.record(FACE, f"SUCCEEDED {skill}")
            return
        code = envelope["failure"]["code"]
        assert code == result.failure.code, (code, result.failure.code)
        assert code != "BACKEND_ERROR", (skill, shown, result.failure.message[:500])
        assert len(result.failure.message) < 2_000, "long values are never echoed"
        fuzz_tally.record(FACE, f"ABORTED {code}")

    try:
        case()
    finally:
        fuzz_tally.timed(FACE, time.perf_counter() - start, SEED)
    assert skill_node.alive(), skill_node.log()[-3000:]
    _good_goal(ros_client)
