"""Queries that name nothing are refused, never read as "any object"; messages quote
the object, not the raw query ("orange the cup" was a verifier's alternative)."""

import pytest

from vlaskills.failures import FailureCode, SkillFailure
from vlaskills.hints import HintAction, HintKind
from vlaskills.perception.query_parser import parse_query
from vlaskills.skills.find_object import find_object, validate_query
from vlaskills.skills.verify_object import contrast_prompts, verify_object


@pytest.mark.parametrize(
    ("query", "message"),
    [
        ("the", "names no object"),
        ("a", "names no object"),
        ("the red one", "names no object"),
        ("grasp the largest", "names no object"),
        ("!!! ???", "names no object"),
        ("чашка", "names no object"),  # the grammar reads English words only
        ("\x01\x02\x03", "control character U+0001 at position 0"),
        ("mug\x00; rm -rf /", "a NUL at position 3"),  # refused, not truncated to "mug"
        ("cup\x1b[2J", "control character U+001B"),
        ("cup\x7f", "control character U+007F"),
        ("", "empty"),
    ],
)
def test_a_query_that_names_no_object_is_invalid(query, message):
    failure = validate_query(query)
    assert isinstance(failure, SkillFailure) and failure.code is FailureCode.INVALID_INPUT
    assert message in failure.message and failure.hints


@pytest.mark.parametrize(
    "query", ["cup", "any object", "the largest object", "the red\tcup", "a mug\n", "thing"]
)
def test_queries_that_name_an_object_pass(query):
    assert validate_query(query) is None


def test_the_parser_says_when_the_noun_is_only_a_placeholder():
    assert parse_query("the").implicit_noun and parse_query("the").noun == "object"
    assert not parse_query("any object").implicit_noun
    assert parse_query("the big red box on the left").phrase == "large red box"


@pytest.mark.parametrize(
    ("description", "first", "second"),
    [
        ("the red cup", "red cup", "orange cup"),
        ("a blue mug", "blue mug", "red mug"),
        ("red", "red", "orange"),
    ],
)
def test_colour_alternatives_are_grammatical(description, first, second):
    prompts = contrast_prompts(description)
    assert prompts[:2] == [first, second]
    assert not any(p.split()[-1] in ("the", "a") or " the " in f" {p} " for p in prompts)


@pytest.mark.model
def test_garbage_queries_find_nothing(perception, coffee):
    for query in ("\x01\x02\x03", "the"):  # both returned the coffee cup, ok: true
        outcome = find_object(perception, coffee, query)
        assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.INVALID_INPUT


@pytest.mark.model
def test_verify_messages_quote_the_object(perception, coffee):
    target = find_object(perception, coffee, "cup").target
    failure = verify_object(perception, coffee, target, "the blue cup")
    assert failure.code is FailureCode.VERIFICATION_FAILED
    assert "against 'red cup'" in failure.message and "the cup" not in failure.message
    (substitute,) = [h for h in failure.hints if h.action is HintAction.CHANGE_QUERY]
    assert substitute.kind is HintKind.SUBSTITUTE and substitute.args == {"query": "red cup"}
