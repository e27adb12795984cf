"""The warm bench's CLI part runs real processes and reports what it measured."""

from __future__ import annotations

import pytest

from vlaskills.bench.warm import format_warm, warm_bench


@pytest.mark.model
@pytest.mark.slow
def test_cold_cli_find_and_its_floor_are_measured_in_the_same_run():
    report = warm_bench(1, faces=("cli",))
    cli = report["cli"]
    assert cli["find"]["exit"] == [0] and cli["floor"]["exit"] == [0]
    assert cli["find"]["wall_ms"] > 0 and cli["floor"]["peak_rss_mb"] > 0
    # the find loads the detector too, then reads the query, segments and answers
    assert cli["find"]["peak_rss_mb"] >= cli["floor"]["peak_rss_mb"]
    assert cli["over_floor_ms"] == round(cli["find"]["wall_ms"] - cli["floor"]["wall_ms"], 1)
    assert len(report["load_start"]) == 3
    assert "cold CLI find" in "\n".join(format_warm(report))
