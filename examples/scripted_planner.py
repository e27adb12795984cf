"""A scripted planner (no LLM) that replans from vlaskills' failures, over MCP.

The user wants "the blue bottle". The planner asks the robot's perception
server (``vlaskills serve`` over stdio, started by the client), and when the
answer is ``ok: false`` it does what an LLM planner would do with the
structured failure — read the code, the evidence (what *was* seen) and the
hints (what to try) — and retries:

- LOW_CONFIDENCE with a "--set key=value" hint → retry with that setting;
- NOT_FOUND / AMBIGUOUS / VERIFICATION_FAILED with "try query '...'" → retry
  with the first suggested query it has not tried (a substitute object), else
  with the bare noun ("bottle");
- "look elsewhere" → the next view (the next image, as if the robot turned).

Run: ``python examples/scripted_planner.py [IMAGE_DIR]`` (default: scikit-image's
astronaut and coffee photos written to a temp dir). Exit 0 when an object was
found, 1 when the planner gave up.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import anyio

from vlaskills.client import Failure, Reply, SkillClient, Source
from vlaskills.failures import FailureCode

GOAL = "blue bottle"
MAX_STEPS = 6
SUBSTITUTE_CODES = (
    FailureCode.NOT_FOUND,
    FailureCode.AMBIGUOUS,
    FailureCode.VERIFICATION_FAILED,
)


def write_views(folder: Path) -> list[Path]:
    """The robot's views: real photos from scikit-image (astronaut first, then coffee)."""
    import cv2
    from skimage import data

    views = []
    for name in ("astronaut", "coffee"):
        path = folder / f"{name}.png"
        cv2.imwrite(str(path), getattr(data, name)()[:, :, ::-1])
        views.append(path)
    return views


def show_failure(failure: Failure) -> None:
    print(f"    ✗ {failure.code}: {failure.message}")
    for seen in failure.seen()[:4]:
        extra = f" ({seen['colour']})" if "colour" in seen else ""
        print(f"      saw {seen['label']}{extra} {seen['score']:.2f} at {seen['bbox']}")
    for hint in failure.hints:
        print(f"      hint: {hint}")


def show_found(reply: Reply) -> None:
    target = reply.target or {}
    box = ", ".join(f"{v:.0f}" for v in target.get("bbox", []))
    print(f"    ✓ found {target.get('label')} {target.get('score', 0):.2f} at [{box}] px")
    print(f"      frame {reply.frame.get('id')} · {sum(reply.timing_ms.values()):.0f} ms")


class Plan:
    """The planner's state: what to ask for, with which settings, in which view."""

    def __init__(self, views: list[Path]) -> None:
        self.views, self.view = views, 0
        self.query, self.settings = GOAL, list[str]()
        self.tried: set[tuple[str, int]] = set()

    def replan(self, failure: Failure) -> str | None:
        """The next step as a sentence, or None to give up."""
        self.tried.add((self.query, self.view))
        new_settings = [s for s in failure.suggested_settings() if s not in self.settings]
        if failure.code is FailureCode.LOW_CONFIDENCE and new_settings:
            self.settings.append(new_settings[0])
            return f"maybe there but weak: retry with set {new_settings[0]}"
        if failure.code in SUBSTITUTE_CODES:
            for query in failure.suggested_queries():
                if (query, self.view) not in self.tried:
                    self.query = query
                    return f"no '{GOAL}' here; the robot suggests '{query}': accept a substitute"
            noun = self.query.split()[-1]
            if (noun, self.view) not in self.tried:
                self.query = noun
                return f"drop the attributes: any '{noun}' will do"
        if any("look elsewhere" in h for h in failure.hints) and self.view + 1 < len(self.views):
            self.view, self.query, self.settings = self.view + 1, GOAL, []
            return f"look elsewhere: turn to view {self.view + 1} ({self.views[self.view].name})"
        return None


async def run(views: list[Path]) -> int:
    plan = Plan(views)
    # the server reads files only under --image-root (docs/security.md): the views' folder
    async with SkillClient.stdio("--image-root", str(views[0].parent)) as robot:
        caps = await robot.capabilities()
        vocab = caps["vocabulary"]
        kind = "open" if vocab["open"] else f"closed, {len(vocab['labels'])} labels"
        latency = caps["latency"].get("find_object", {}).get("median_ms")
        print(f"robot perception: detector {caps['backends']['detector']['selected']} ({kind}),")
        print(f"  find_object ≈ {latency} ms on this machine")
        print(f"goal: fetch the {GOAL}\n")
        for step in range(1, MAX_STEPS + 1):
            view = plan.views[plan.view]
            shown = f", set {plan.settings}" if plan.settings else ""
            print(f"[{step}] find_object('{plan.query}') in {view.name}{shown}")
            reply = await robot.find_object(plan.query, Source.file(str(view)), plan.settings)
            if reply.ok:
                show_found(reply)
                print(f"\nplan: pick up the {(reply.target or {}).get('label', plan.query)}")
                return 0
            assert reply.failure is not None
            show_failure(reply.failure)
            decision = plan.replan(reply.failure)
            if decision is None:
                print("    → no hint left to follow: report to the user")
                return 1
            print(f"    → {decision}")
    print("gave up after", MAX_STEPS, "steps")
    return 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("views", nargs="?", help="directory of images (default: scikit-image)")
    args = parser.parse_args()
    if args.views:
        views = sorted(p for p in Path(args.views).iterdir() if p.suffix in (".png", ".jpg"))
        return anyio.run(run, views)
    with tempfile.TemporaryDirectory(prefix="vlaskills-planner-") as tmp:
        return anyio.run(run, write_views(Path(tmp)))


if __name__ == "__main__":
    sys.exit(main())
