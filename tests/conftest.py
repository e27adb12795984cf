"""Shared fixtures: the model store (filled by `make setup`), real sample frames, a runtime."""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vlaskills.models import ModelStatus, ModelStore, default_cache_dir
from vlaskills.runtime import Perception
from vlaskills.samples import sample_frame
from vlaskills.types import Frame

# Any test process that starts rclpy must keep DDS discovery on the loopback.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(1, 100)))


@pytest.fixture(scope="session")
def model_store() -> ModelStore:
    """The real model cache; every built-in model must be pulled (`make setup` does it)."""
    store = ModelStore(default_cache_dir())
    missing = [n for n in store.specs if store.status(n) is not ModelStatus.READY]
    if missing:
        pytest.fail(f"models not ready: {missing}; run `vlaskills models pull` (make setup)")
    return store


@pytest.fixture(scope="session")
def perception(model_store: ModelStore) -> Perception:
    """The default CPU configuration, shared across tests (backends load once)."""
    return Perception(models=model_store)


@pytest.fixture(scope="session")
def coffee() -> Frame:
    from skimage import data

    return Frame(rgb=data.coffee())


@pytest.fixture(scope="session")
def astronaut() -> Frame:
    from skimage import data

    return Frame(rgb=data.astronaut())


@pytest.fixture(scope="session")
def motorcycle() -> Frame:
    """Middlebury 2014 motorcycle at 640x480 with ground-truth metric depth and intrinsics."""
    return sample_frame()[0]


@pytest.fixture(scope="session")
def middlebury() -> Frame:
    """Middlebury 2014 motorcycle at its native 741x500, as a camera delivers it."""
    from vlaskills.samples import middlebury_frame

    return middlebury_frame()


@pytest.fixture(scope="session")
def samples(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The real sample frames written to files, as a user would pass them to the CLI."""
    import cv2
    from skimage import data

    out = tmp_path_factory.mktemp("samples")
    for name in ("coffee", "astronaut"):
        cv2.imwrite(str(out / f"{name}.png"), getattr(data, name)()[:, :, ::-1])
    frame = sample_frame()[0]
    assert frame.depth is not None and frame.intrinsics is not None
    cv2.imwrite(str(out / "motorcycle.png"), frame.rgb[:, :, ::-1])
    cv2.imwrite(str(out / "motorcycle_depth.png"), np.round(frame.depth * 1000).astype(np.uint16))
    np.save(out / "motorcycle_depth.npy", frame.depth)
    k = frame.intrinsics
    (out / "intrinsics.txt").write_text(f"{k.fx},{k.fy},{k.cx},{k.cy}")
    return out


# --- fuzz totals (tests/test_fuzz_*.py, tests/ros/test_fuzz_ros.py) ----------------------


class FuzzTally:
    """Generated cases per face and outcome, and the time each face took; printed in the
    terminal summary at the end of the run (with or without -s)."""

    def __init__(self) -> None:
        from collections import Counter

        self.cases: dict[str, Counter[str]] = {}
        self.seconds: dict[str, float] = {}
        self.seeds: dict[str, int] = {}

    def record(self, face: str, outcome: str) -> None:
        from collections import Counter

        self.cases.setdefault(face, Counter())[outcome] += 1

    def timed(self, face: str, seconds: float, seed: int) -> None:
        self.seconds[face] = self.seconds.get(face, 0.0) + seconds
        self.seeds[face] = seed

    def lines(self) -> list[str]:
        out = []
        total = 0
        for face, counter in self.cases.items():
            n = sum(counter.values())
            total += n
            outcomes = ", ".join(f"{k}: {v}" for k, v in counter.most_common())
            seconds = self.seconds.get(face)
            took = f" in {seconds:.1f} s" if seconds is not None else ""
            seed = f", seed {self.seeds[face]}" if face in self.seeds else ""
            out.append(f"{face}: {n} cases{took}{seed} ({outcomes})")
        scale = os.environ.get("VLASKILLS_FUZZ_SCALE", "1")
        seconds = sum(self.seconds.values())
        out.append(f"fuzz total: {total} generated cases in {seconds:.1f} s (scale {scale})")
        return out


_FUZZ = pytest.StashKey[FuzzTally]()


@pytest.fixture(scope="session")
def fuzz_tally(request: pytest.FixtureRequest) -> FuzzTally:
    stash = request.config.stash
    if _FUZZ not in stash:
        stash[_FUZZ] = FuzzTally()
    return stash[_FUZZ]


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    tally = config.stash.get(_FUZZ, None)
    if tally is None or not tally.cases:
        return
    terminalreporter.section("fuzz totals")
    for line in tally.lines():
        terminalreporter.write_line(line)
