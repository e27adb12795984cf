"""The inference queue on the real SkillServer and the real default models, with real threads:
FIFO order, no starvation among four clients, a queued cancel never runs, a full queue
answers at once; the queue length is a checked config parameter."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

from vlaskills.config import ServingConfig, field_help, field_rule, load_config, override_config
from vlaskills.failures import Cancelled, ConfigError, FailureCode, SkillFailure
from vlaskills.hints import HintAction
from vlaskills.mcp.service import SkillService
from vlaskills.runtime import Perception
from vlaskills.serving import SkillServer
from vlaskills.serving.queue import InferenceQueue, QueueFull
from vlaskills.types import Frame

pytestmark = pytest.mark.model

QUERY = {"query": "coffee cup"}
JOIN_S = 120.0  # a liveness bound for the worker threads, never a speed assertion


def _server(perception: Perception, queue_length: int | None = None) -> SkillServer:
    if queue_length is None:
        return SkillServer(perception)
    config = override_config(perception.config, [f"serving.queue_length={queue_length}"])
    return SkillServer(perception.derive(config))


def _until(condition: Callable[[], bool], what: str, timeout: float = JOIN_S) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up waiting: {what}")
        time.sleep(0.002)


class Client(threading.Thread):
    """One planner: ``runs`` find_object calls one after the other on the shared server."""

    def __init__(self, name: str, server: SkillServer, frame: Frame, log: list[str], runs: int = 1,
                 cancel: threading.Event | None = None) -> None:  # fmt: skip
        super().__init__(name=name, daemon=True)
        self.server, self.frame, self.log, self.runs, self.cancel = server, frame, log, runs, cancel
        self.outcomes: list[Any] = []
        self.stages: list[str] = []

    def on_stage(self, stage: str) -> None:
        if not self.stages or self.stages[-1] == "<end>":
            self.log.append(self.name)  # the first stage of a run: it holds the models
        self.stages.append(stage)

    def run(self) -> None:
        for _ in range(self.runs):
            context = self.server.context(self.cancel, self.on_stage)
            self.outcomes.append(self.server.run("find_object", self.frame, QUERY, context=context))
            self.stages.append("<end>")


def _queue_in_order(server: SkillServer, clients: list[Client]) -> None:
    """Start each client once the one before it waits in the queue (the slot is held)."""
    for i, client in enumerate(clients, start=1):
        client.start()
        _until(lambda i=i: server.queue.stats().waiting == i, f"{i} calls queued")


def test_calls_run_first_come_first_served(perception: Perception, coffee: Frame):
    server = _server(perception)
    server.load()
    log: list[str] = []
    clients = [Client(f"client{i}", server, coffee, log) for i in range(5)]
    with server.lock:  # hold the models while the calls line up
        _queue_in_order(server, clients)
        assert log == []  # nothing ran while the slot was held
    for client in clients:
        client.join(JOIN_S)
    assert log == [c.name for c in clients]
    for client in clients:
        (outcome,) = client.outcomes
        assert not isinstance(outcome, SkillFailure) and outcome.target.label
    stats = server.queue.stats()
    assert (stats.waiting, stats.running, stats.refused, stats.cancelled) == (0, False, 0, 0)


def test_four_clients_share_the_models_without_starving(perception: Perception, coffee: Frame):
    server = _server(perception)
    server.load()
    log: list[str] = []
    rounds = 3
    clients = [Client(f"planner{i}", server, coffee, log, runs=rounds) for i in range(4)]
    with server.lock:
        _queue_in_order(server, clients)
    for client in clients:
        client.join(JOIN_S)
        assert not client.is_alive()
    assert sorted(log) == sorted(c.name for c in clients for _ in range(rounds))
    for client in clients:
        assert all(not isinstance(o, SkillFailure) for o in client.outcomes), client.outcomes
        # between two runs of one client, each other client ran at most once (FIFO)
        mine = [i for i, name in enumerate(log) if name == client.name]
        gaps = [b - a - 1 for a, b in itertools.pairwise(mine)]
        assert mine[0] < len(clients) and max(gaps) <= len(clients) - 1, (client.name, log)


def test_a_call_cancelled_while_queued_never_runs(perception: Perception, coffee: Frame):
    server = _server(perception)
    log: list[str] = []
    cancel = threading.Event()
    waiting = Client("cancelled", server, coffee, log, cancel=cancel)
    behind = Client("behind", server, coffee, log)
    with server.lock:
        _queue_in_order(server, [waiting, behind])
        cancel.set()
        waiting.join(JOIN_S)  # it leaves the line while the slot is still held
        assert not waiting.is_alive()
        assert server.queue.stats().waiting == 1  # the call behind it moved up
    behind.join(JOIN_S)
    (outcome,) = waiting.outcomes
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.CANCELLED
    assert "queued" in outcome.message
    assert waiting.stages == ["<end>"]  # no stage of the skill ever started
    assert log == ["behind"]
    assert server.queue.stats().cancelled == 1


def test_a_full_queue_answers_at_once(perception: Perception, coffee: Frame):
    server = _server(perception, queue_length=2)
    assert server.queue.capacity == 2
    log: list[str] = []
    queued = [Client(f"queued{i}", server, coffee, log) for i in range(2)]
    refused = Client("refused", server, coffee, log)
    with server.lock:
        _queue_in_order(server, queued)
        refused.start()
        refused.join(JOIN_S)  # answered while the models are still busy: it never waited
        assert not refused.is_alive()
        assert server.queue.stats().waiting == 2
    for client in queued:
        client.join(JOIN_S)
    (outcome,) = refused.outcomes
    assert isinstance(outcome, SkillFailure) and outcome.code is FailureCode.BACKEND_UNAVAILABLE
    assert outcome.evidence["queue"] == {"waiting": 2, "capacity": 2, "running": 1}
    assert any(h.action is HintAction.ADVICE and "retry later" in h.text for h in outcome.hints)
    assert refused.stages == ["<end>"] and sorted(log) == ["queued0", "queued1"]
    assert all(not isinstance(c.outcomes[0], SkillFailure) for c in queued)
    assert server.queue.stats().refused == 1


def test_the_mcp_service_answers_a_full_queue_with_a_failure_envelope(
    perception: Perception, coffee: Frame, samples
):
    config = override_config(perception.config, ["serving.queue_length=0"])
    service = SkillService(perception.derive(config), image_root=samples)
    answers: list[dict[str, Any]] = []
    with service.server.lock:
        thread = threading.Thread(
            target=lambda: answers.append(
                service.call("find_object", {"query": "cup", "image": str(samples / "coffee.png")})
            )
        )
        thread.start()
        thread.join(JOIN_S)
        assert not thread.is_alive()
    (answer,) = answers
    assert answer["ok"] is False and answer["failure"]["code"] == "BACKEND_UNAVAILABLE"
    assert answer["failure"]["evidence"]["queue"]["capacity"] == 0


def test_an_mcp_call_cancelled_while_queued_leaves_without_running(perception: Perception, samples):
    service = SkillService(perception, image_root=samples)
    cancel = threading.Event()
    raised: list[BaseException] = []

    def call() -> None:
        try:
            service.call(
                "find_object", {"query": "cup", "image": str(samples / "coffee.png")}, cancel
            )
        except Cancelled as exc:
            raised.append(exc)

    thread = threading.Thread(target=call)
    with service.server.lock:
        thread.start()
        _until(lambda: service.server.queue.stats().waiting == 1, "the call queued")
        cancel.set()  # what the MCP server does on notifications/cancelled or its timeout
        thread.join(JOIN_S)
        assert not thread.is_alive()  # it left while the models were still held
    assert len(raised) == 1 and "queued" in raised[0].message
    assert not service.latency.has("find_object")  # it never ran
    assert service.server.queue.stats().cancelled == 1


def test_set_config_changes_the_queue_length(perception: Perception):
    server = _server(perception)
    assert server.queue.capacity == load_config().serving.queue_length == 8
    server.set_config(override_config(server.config, ["serving.queue_length=3"]))
    assert server.queue.capacity == 3


@pytest.mark.parametrize(
    ("value", "error"),
    [("-1", "serving.queue_length"), ("1025", "serving.queue_length"), ("two", "queue_length")],
)
def test_the_queue_length_is_range_checked(value: str, error: str):
    with pytest.raises(ConfigError, match=error):
        load_config(None, [f"serving.queue_length={value}"])


def test_the_queue_length_is_documented_and_not_a_per_call_setting(
    perception: Perception, coffee: Frame
):
    assert "0" in field_rule(ServingConfig, "queue_length")
    assert "BACKEND_UNAVAILABLE" in field_help(ServingConfig, "queue_length")
    server = _server(perception)
    got = server.run("find_object", coffee, QUERY, ["serving.queue_length=100"])
    assert isinstance(got, SkillFailure) and got.code is FailureCode.INVALID_INPUT


def test_the_queue_is_reentrant_for_its_holder_and_refuses_bad_capacity():
    queue = InferenceQueue(0)
    seen: list[object] = []

    def attempt() -> None:
        seen.append(queue.acquire(blocking=False))  # the lock protocol: busy, not granted
        try:
            with queue.slot():
                seen.append("ran")
        except QueueFull as exc:
            seen.append(exc.to_failure().code)

    with queue.slot(), queue.slot():  # the holder's nested call (a face around run())
        assert queue.held_by_me() and queue.stats().running
        thread = threading.Thread(target=attempt)
        thread.start()
        thread.join(JOIN_S)
    assert seen == [False, FailureCode.BACKEND_UNAVAILABLE]
    assert not queue.stats().running and not queue.held_by_me()
    assert queue.acquire(blocking=False)  # free again: granted at once
    queue.release()
    with pytest.raises(ValueError, match="capacity"):
        InferenceQueue(-1)


def test_on_idle_runs_when_the_last_holder_leaves_and_nobody_waits():
    idle: list[int] = []
    queue = InferenceQueue(2, on_idle=lambda: idle.append(queue.stats().waiting))
    entered, go = threading.Event(), threading.Event()

    def second_call() -> None:
        with queue.slot():
            entered.set()
            go.wait(JOIN_S)

    with queue.slot():
        with queue.slot():  # the holder's nested call: not idle when it returns
            pass
        assert idle == []
        thread = threading.Thread(target=second_call)
        thread.start()
        deadline = time.monotonic() + JOIN_S
        while queue.stats().waiting == 0 and time.monotonic() < deadline:
            time.sleep(0.005)
    # handed to the waiting call: the models are not idle
    assert entered.wait(JOIN_S) and idle == []
    go.set()
    thread.join(JOIN_S)
    assert idle == [0]  # the second call left with nobody behind it
