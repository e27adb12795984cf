"""The serving layer on the real runtime: derived runtimes, the lock, failures, envelopes,
the exit table."""

from __future__ import annotations

import threading

import pytest

from vlaskills.config import FramesConfig
from vlaskills.failures import (
    BackendError,
    Cancelled,
    ConfigError,
    FailureCode,
    InputError,
    ModelMissingError,
    SkillFailure,
    UsageError,
)
from vlaskills.runtime import Perception
from vlaskills.serving import (
    CONTRACT_VERSION,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    SkillServer,
    envelope,
    exit_status,
    failure_of,
)
from vlaskills.types import Frame

pytestmark = pytest.mark.model


def test_overrides_derive_cached_runtimes_bounded_least_recently_used(perception: Perception):
    server = SkillServer(perception, cache_size=2)
    assert server.runtime_for(()) is perception
    low = server.runtime_for(["detection.score_threshold=0.2"])
    assert low.config.detection.score_threshold == 0.2
    assert server.runtime_for(["detection.score_threshold=0.2"]) is low
    high = server.runtime_for(["detection.score_threshold=0.6"])
    assert server.runtime_for(["detection.score_threshold=0.2"]) is low  # now the most recent
    server.runtime_for(["detection.score_threshold=0.4"])  # evicts 0.6, the least recent
    assert server.runtime_for(["detection.score_threshold=0.2"]) is low
    assert server.runtime_for(["detection.score_threshold=0.6"]) is not high


def test_a_call_never_changes_paths_and_frames_come_from_the_face(perception: Perception):
    server = SkillServer(perception)
    with pytest.raises(ConfigError):
        server.runtime_for(["model_cache=/tmp"])
    frames = FramesConfig(base_frame="base_link")
    assert server.runtime_for((), frames).config.frames.base_frame == "base_link"
    assert server.runtime_for((), frames) is server.runtime_for((), frames)


def test_run_answers_misuse_and_cancels_as_failures(perception: Perception, coffee: Frame):
    server = SkillServer(perception)
    bad = server.run("find_object", coffee, {"query": "cup"}, ["model_cache=/tmp"])
    assert isinstance(bad, SkillFailure) and bad.code is FailureCode.INVALID_INPUT
    cancel = threading.Event()
    cancel.set()
    stopped = server.run("find_object", coffee, {"query": "cup"}, context=server.context(cancel))
    assert isinstance(stopped, SkillFailure) and stopped.code is FailureCode.CANCELLED
    found = server.run("find_object", coffee, {"query": "coffee cup"})
    assert not isinstance(found, SkillFailure) and found.target.label


def test_one_inference_at_a_time(perception: Perception, coffee: Frame):
    server = SkillServer(perception)
    others_got_the_lock: list[bool] = []

    def try_from_another_thread(stage: str) -> None:
        def attempt() -> None:
            got = server.lock.acquire(blocking=False)
            others_got_the_lock.append(got)
            if got:
                server.lock.release()

        thread = threading.Thread(target=attempt)
        thread.start()
        thread.join()

    context = server.context(on_stage=try_from_another_thread)
    server.run("find_object", coffee, {"query": "coffee cup"}, context=context)
    assert others_got_the_lock and not any(others_got_the_lock)
    assert server.lock.acquire(blocking=False)  # free again after the run
    server.lock.release()


def test_unload_and_set_config_keep_the_config_and_drop_derived(perception: Perception):
    server = SkillServer(perception)
    derived = server.runtime_for(["detection.score_threshold=0.3"])
    server.unload()
    assert server.perception is not perception and server.config == perception.config
    assert server.runtime_for(["detection.score_threshold=0.3"]) is not derived


def test_the_envelope_shape():
    failure = SkillFailure(FailureCode.NOT_FOUND, "no cup", hints=("look elsewhere",))
    out = envelope("find_object", failure, {"model": 1.0}, result={"tree": "t"}, frame={})
    assert list(out) == [
        "ok",
        "skill",
        "result",
        "failure",
        "timing_ms",
        "contract_version",
        "frame",
    ]
    assert out["ok"] is False and out["contract_version"] == CONTRACT_VERSION == 2
    assert out["failure"]["hints"][0]["text"] == "look elsewhere"
    assert envelope("plugins", result={"backends": []}) == {
        "ok": True,
        "skill": "plugins",
        "result": {"backends": []},
        "contract_version": CONTRACT_VERSION,
    }
    with pytest.raises(ValueError, match="neither"):
        envelope("find_object")


@pytest.mark.parametrize(
    ("outcome", "status"),
    [
        (None, EXIT_OK),
        (SkillFailure(FailureCode.NOT_FOUND, "no cup"), EXIT_FAILURE),
        (SkillFailure(FailureCode.BACKEND_UNAVAILABLE, "no model"), EXIT_FAILURE),
        (SkillFailure(FailureCode.INVALID_INPUT, "empty query"), EXIT_USAGE),
        (SkillFailure(FailureCode.CANCELLED, "interrupted"), EXIT_INTERRUPTED),
        (UsageError("--no-such-option"), EXIT_USAGE),
        (ConfigError("detection.no_such_key: unknown key"), EXIT_USAGE),
        (InputError("depth without intrinsics", code=FailureCode.NO_CAMERA_INFO), EXIT_USAGE),
        (ModelMissingError("run: vlaskills models pull x"), EXIT_FAILURE),
        (BackendError("the detector crashed"), EXIT_FAILURE),
        (Cancelled("cancelled"), EXIT_INTERRUPTED),
        (KeyboardInterrupt(), EXIT_INTERRUPTED),
        (RuntimeError("a bug"), EXIT_FAILURE),
    ],
)
def test_the_exit_table(outcome, status):
    assert exit_status(outcome) == status


def test_a_bug_becomes_a_backend_error_and_misuse_keeps_its_code():
    assert failure_of(RuntimeError("boom"), "find_object").code is FailureCode.BACKEND_ERROR
    usage = failure_of(UsageError("argument 'box': expected 4 items"))
    assert usage.code is FailureCode.INVALID_INPUT
    assert UsageError("x", hints=("see --help",)).data() == {
        "code": "INVALID_INPUT",
        "hints": [h.to_json() for h in UsageError("x", hints=("see --help",)).hints],
    }
