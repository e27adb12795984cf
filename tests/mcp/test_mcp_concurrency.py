"""Four planners at once over streamable HTTP: one real `vlaskills serve --http`, four
official MCP clients calling concurrently through the bounded FIFO inference queue."""

from __future__ import annotations

from pathlib import Path

import anyio
import pytest

from tests.mcp.conftest import COFFEE_CUP, TOKEN, HttpServer, iou
from vlaskills.client import SkillClient, Source
from vlaskills.failures import FailureCode
from vlaskills.hints import HintAction

pytestmark = pytest.mark.model

CLIENTS = 4
CALLS = 3  # answered finds each client needs
MAX_TRIES = 200  # a liveness bound on refusals per client, never a speed assertion


def test_four_http_clients_share_the_models_and_a_full_queue_asks_them_to_retry(samples: Path):
    # a queue of 2 behind the running call: four clients at once overflow it now and then
    server = HttpServer(
        "--token", TOKEN, "--image-root", str(samples), "--set", "serving.queue_length=2"
    )
    answered: dict[int, list[list[float]]] = {i: [] for i in range(CLIENTS)}
    refusals: list[dict] = []

    async def planner(i: int) -> None:
        async with SkillClient.http(server.url, token=TOKEN) as robot:
            for _ in range(MAX_TRIES):
                if len(answered[i]) == CALLS:
                    return
                reply = await robot.find_object(
                    "coffee cup", Source.file(str(samples / "coffee.png"))
                )
                if reply.ok:
                    assert reply.target is not None
                    answered[i].append(list(reply.target["bbox"]))
                    continue
                assert reply.failure is not None
                assert reply.failure.code is FailureCode.BACKEND_UNAVAILABLE, reply.failure
                refusals.append(dict(reply.failure.evidence))
                assert any(
                    h.action is HintAction.ADVICE and "retry later" in h.text
                    for h in reply.failure.hints
                )
                await anyio.sleep(0.05)  # the hint: retry later

    async def scenario() -> None:
        async with anyio.create_task_group() as group:
            for i in range(CLIENTS):
                group.start_soon(planner, i)

    try:
        anyio.run(scenario)
    finally:
        server.stop()
    for i, boxes in answered.items():  # every client was served: none starved
        assert len(boxes) == CALLS, (i, answered)
        assert all(iou(box, COFFEE_CUP) >= 0.5 for box in boxes)
    for evidence in refusals:
        assert evidence["queue"]["capacity"] == 2 and evidence["queue"]["waiting"] == 2
