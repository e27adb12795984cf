"""Hints as data: each action's args are checked, JSON round-trips, faces render them."""

from __future__ import annotations

import pytest

from vlaskills.client import Reply
from vlaskills.config import load_config
from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import Hint, HintAction, HintKind, as_hint, overrides, render_cli

RELAX = Hint.retry_with({"detection.score_threshold": 0.2}, "relax the score threshold to 0.2")


def test_the_design_shape():
    assert RELAX.to_json() == {
        "action": "retry_with",
        "args": {"set": {"detection.score_threshold": 0.2}},
        "text": "relax the score threshold to 0.2",
        "kind": "recovery",
    }
    assert Hint.from_json(RELAX.to_json()) == RELAX and hash(Hint.from_json(RELAX.to_json()))


@pytest.mark.parametrize(
    ("action", "args", "error"),
    [
        ("change_query", {}, "expected args.'query'."),
        ("change_query", {"query": " "}, "expected a query"),
        ("retry_with", {"set": {}}, "at least one setting"),
        ("retry_with", {"set": "k=v"}, "expected Mapping"),
        ("verify_candidate", {"description": "mug", "box": [1, 2, 3]}, "4 numbers"),
        ("move_camera", {"how": "sideways"}, "expected one of"),
        ("enable_backend", {"role": "verifier"}, "expected args.'backend'."),
        ("advice", {"query": "mug"}, "unknown args"),
        ("jump", {}, "is not a valid HintAction"),
    ],
)
def test_each_action_checks_its_args(action, args, error):
    with pytest.raises(ValueError, match=error):
        Hint(action, "a sentence", args)


def test_kinds_and_the_coercion_of_a_bare_sentence():
    assert Hint.change_query("cat", "a cat is in view", substitute=True).kind is HintKind.SUBSTITUTE
    assert Hint.change_query("bicycle", "if bike means bicycle", clarify=True).kind == "clarify"
    with pytest.raises(ValueError, match="not both"):
        Hint.change_query("cat", "x", substitute=True, clarify=True)
    advice = as_hint("report it")
    assert advice.action is HintAction.ADVICE and advice.args == {}
    failure = SkillFailure(FailureCode.NOT_FOUND, "no mug", hints=("look around", RELAX))
    assert [h.action for h in failure.hints] == [HintAction.ADVICE, HintAction.RETRY_WITH]
    assert failure.hint_texts() == ["look around", "relax the score threshold to 0.2"]


def test_the_cli_renders_the_flags_and_overrides_parse_back():
    assert render_cli(RELAX) == (
        "relax the score threshold to 0.2: --set detection.score_threshold=0.2"
    )
    switch = Hint.retry_with({"zoom.enabled": True, "detector.fusion.members": ["nanodet"]}, "t")
    assert overrides(switch) == ["zoom.enabled=true", 'detector.fusion.members=["nanodet"]']
    config = load_config(overrides=overrides(switch) + overrides(RELAX))
    assert config.zoom.enabled is True and config.detection.score_threshold == 0.2
    cat = Hint.change_query("cat", "'cat' is in view, a different object", substitute=True)
    assert render_cli(cat) == "substitute: 'cat' is in view, a different object: --query 'cat'"
    pull = Hint.fix_setup("vlaskills models pull u2netp", "pull the model")
    assert render_cli(pull) == "pull the model: vlaskills models pull u2netp"
    verify = Hint.verify_candidate("kitten", (2.4, 0.5, 428.3, 299.2), "confirm it", "Cat")
    assert render_cli(verify).endswith(
        "vlaskills verify IMAGE --query 'kitten' --box 2.4,0.5,428.3,299.2"
    )


def test_the_client_reads_hints_as_data():
    failure = SkillFailure(
        FailureCode.LOW_CONFIDENCE,
        "maybe a mug",
        hints=(
            RELAX,
            Hint.verify_candidate("mug", [1, 2, 30, 40], "confirm the cup is a mug", "cup"),
            Hint.change_query("cup", "a cup is in view", substitute=True),
            Hint.change_query("the mug on the left", "say which", clarify=True),
            Hint.move_camera("closer", "move closer"),
        ),
    )
    reply = Reply.from_json({"ok": False, "skill": "find_object", "failure": failure.to_json()})
    got = reply.failure
    assert got is not None and got.hints == failure.hints
    assert [h.action for h in got.recovery_hints()] == [
        "retry_with",
        "verify_candidate",
        "move_camera",
    ]
    assert got.suggested_settings() == ["detection.score_threshold=0.2"]
    assert got.suggested_queries() == []  # neither the substitute nor the clarification
    assert got.suggested_queries(substitutes=True) == ["cup"]
    assert [h.args["query"] for h in got.clarifications()] == ["the mug on the left"]
    assert got.candidates_to_verify()[0].args["box"] == [1.0, 2.0, 30.0, 40.0]
    # a contract-1 server's strings are advice, never parsed
    old = Reply.from_json(
        {
            "ok": False,
            "skill": "x",
            "failure": {"code": "NOT_FOUND", "message": "m", "hints": ["try query 'cup'"]},
        }
    )
    assert old.failure is not None and old.failure.hints[0].action is HintAction.ADVICE
    assert old.failure.suggested_queries(substitutes=True) == []
