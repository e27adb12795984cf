"""A scripted planner (no LLM) that replans from vlaskills' failures, over MCP.

The user wants "the blue bottle". The planner asks the robot's perception
server (``vlaskills serve`` over stdio, started by the client), and when the
answer is ``ok: false`` it does what an LLM planner would do with the
structured failure — read the code, the evidence (what *was* seen) and the
hints (data: ``action``, ``args``, ``kind``) — and acts:

- **recovery** hints first (they pursue the object asked for): ``change_query``
  → ask again with ``args.query``; ``retry_with`` → ask again with
  ``args.set``; ``verify_candidate`` → verify_object on ``args.box``;
  ``move_camera`` "elsewhere" → the next view (the next image, as if the robot
  turned);
- **substitute** hints (a different object in view) only with
  ``--substitutes``, saying that the planner changed object;
- **clarify** hints never (a script cannot tell which one the user meant).

Run: ``python examples/scripted_planner.py [IMAGE_DIR] [--substitutes]``
(default: scikit-image's astronaut and coffee photos written to a temp dir).
Exit 0 when an object was found, 1 when the planner gave up.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import anyio

from vlaskills.client import Failure, Reply, SkillClient, Source
from vlaskills.hints import Hint, HintAction, overrides, render_cli

GOAL = "blue bottle"
MAX_STEPS = 6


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
        print(f"      hint ({hint.kind}, {hint.action}): {render_cli(hint)}")


def show_found(reply: Reply) -> None:
    target = reply.target or {}
    box = ", ".join(f"{v:.0f}" for v in target.get("bbox", []))
    print(f"    ✓ found {target.get('label')} {target.get('score', 0):.2f} at [{box}] px")
    print(f"      frame {reply.frame.get('id')} · {sum(reply.timing_ms.values()):.0f} ms")


class Plan:
    """The planner's state: what to ask for, with which settings, in which view."""

    def __init__(self, views: list[Path], substitutes: bool = False) -> None:
        self.views, self.view = views, 0
        self.query, self.settings = GOAL, list[str]()
        self.substitutes = substitutes
        self.verify: Hint | None = None  # a candidate to confirm next
        self.followed: set[tuple[Hint, int]] = set()
        self.changed_object = False

    def replan(self, failure: Failure) -> str | None:
        """The next step as a sentence, or None to give up."""
        for hint in failure.recovery_hints():
            if (hint, self.view) in self.followed:
                continue
            step = self._follow(hint)
            if step is not None:
                self.followed.add((hint, self.view if hint.action != "move_camera" else -1))
                return f"recover: {step}"
        if self.substitutes:
            for hint in failure.substitutes():
                if (hint, self.view) in self.followed:
                    continue
                self.followed.add((hint, self.view))
                self.query, self.changed_object = hint.args["query"], True
                return f"substitute: CHANGED OBJECT from '{GOAL}' to '{self.query}' ({hint.text})"
        return None

    def _follow(self, hint: Hint) -> str | None:
        if hint.action is HintAction.CHANGE_QUERY:
            self.query = hint.args["query"]
            return f"{hint.text}: ask for '{self.query}'"
        if hint.action is HintAction.RETRY_WITH:
            self.settings += [o for o in overrides(hint) if o not in self.settings]
            return f"{hint.text}: retry with set {overrides(hint)}"
        if hint.action is HintAction.VERIFY_CANDIDATE:
            self.verify = hint
            return f"{hint.text}: verify_object('{hint.args['description']}') on its box"
        if hint.action is HintAction.MOVE_CAMERA and hint.args["how"] == "elsewhere":
            if self.view + 1 < len(self.views):
                self.view, self.query, self.settings = self.view + 1, GOAL, []
                return f"{hint.text}: turn to view {self.view + 1} ({self.views[self.view].name})"
        return None  # closer, enable a backend, fix the set-up: not for a script


async def run(views: list[Path], substitutes: bool) -> int:
    plan = Plan(views, substitutes)
    # the server reads files only under --image-root (docs/security.md): the views' folder
    async with SkillClient.stdio("--image-root", str(views[0].parent)) as robot:
        caps = await robot.capabilities()
        vocab = caps["vocabulary"]
        kind = "open" if vocab["open"] else f"closed, {len(vocab['labels'])} labels"
        latency = caps["latency"].get("find_object", {}).get("median_ms")
        print(f"robot perception: detector {caps['backends']['detector']['selected']} ({kind}),")
        print(f"  find_object ≈ {latency} ms on this machine")
        print(f"goal: fetch the {GOAL}" + (" (substitutes accepted)" if substitutes else ""))
        print()
        for step in range(1, MAX_STEPS + 1):
            view = plan.views[plan.view]
            shown = f", set {plan.settings}" if plan.settings else ""
            source = Source.file(str(view))
            if plan.verify is not None:
                hint, plan.verify = plan.verify, None
                print(f"[{step}] verify_object('{hint.args['description']}') in {view.name}")
                reply = await robot.verify_hint(hint, source, plan.settings)
            else:
                print(f"[{step}] find_object('{plan.query}') in {view.name}{shown}")
                reply = await robot.find_object(plan.query, source, plan.settings)
            if reply.ok:
                show_found(reply)
                label = (reply.target or {}).get("label", plan.query)
                if plan.changed_object:
                    print(f"\nplan: no {GOAL}; the user accepted a substitute: the {label}")
                else:
                    print(f"\nplan: pick up the {label}")
                return 0
            assert reply.failure is not None
            show_failure(reply.failure)
            decision = plan.replan(reply.failure)
            if decision is None and plan.view + 1 < len(plan.views):
                # the planner's own policy, not a hint: nothing left to try here
                plan.view, plan.query, plan.settings = plan.view + 1, GOAL, []
                decision = f"nothing left to try here: turn to view {plan.view + 1}"
            if decision is None:
                print("    → no hint left to follow: report to the user")
                return 1
            print(f"    → {decision}")
    print("gave up after", MAX_STEPS, "steps")
    return 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("views", nargs="?", help="directory of images (default: scikit-image)")
    parser.add_argument(
        "--substitutes", action="store_true", help="accept a different object in view"
    )
    args = parser.parse_args()
    if args.views:
        views = sorted(p for p in Path(args.views).iterdir() if p.suffix in (".png", ".jpg"))
        return anyio.run(run, views, args.substitutes)
    with tempfile.TemporaryDirectory(prefix="vlaskills-planner-") as tmp:
        return anyio.run(run, write_views(Path(tmp)), args.substitutes)


if __name__ == "__main__":
    sys.exit(main())
