"""A deliberately slow detector, installed into test servers through a real entry point.

Each 50 ms step runs inside a ``timings.stage``, the boundary where a
cancelled run stops; the number of steps it ran is written to
``$SLOW_PLUGIN_LOG`` so a test can tell a stopped run from an abandoned one.
"""

import os
import time
from dataclasses import dataclass
from pathlib import Path

from vlaskills import Detections, hookimpl
from vlaskills.timing import RunContext


@dataclass(frozen=True)
class SlowParams:
    seconds: float = 30.0  # how long one detect() takes when nobody stops it
    step: float = 0.05


class SlowDetector:
    vocabulary = ("thing",)

    def __init__(self, params, models):
        self.params = params

    def load(self):
        pass

    def detect(self, rgb, *, prompts=None, timings=None):
        timings = timings or RunContext()
        steps = 0
        try:
            for _ in range(int(self.params.seconds / self.params.step)):
                with timings.stage("slow"):
                    time.sleep(self.params.step)
                steps += 1
        finally:
            if log := os.environ.get("SLOW_PLUGIN_LOG"):
                with Path(log).open("a") as out:
                    out.write(f"{steps}\n")
        return Detections.empty()


@hookimpl
def register_detectors(register):
    register("slow", SlowDetector, params=SlowParams, description="sleeps; for cancel tests")
