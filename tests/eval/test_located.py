"""The eval measures where objects are, whatever a detector calls them.

Generated scenes with the true boxes not fed and the depth_objects detector: the
class-agnostic recall (objects at most 30 % occluded), precision and shape label
accuracy, per noise preset and clutter level.
"""

from __future__ import annotations

import dataclasses

from vlaskills.config import load_config
from vlaskills.eval.feed import eval_registry
from vlaskills.eval.report import lookup, summarise, to_markdown
from vlaskills.eval.runner import run_eval
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.runtime import Perception


def test_depth_objects_end_to_end_on_generated_scenes():
    frames = []
    for layout, seed in (("tabletop", 0), ("shelf", 2)):
        for case in generate_scene(SceneSpec(layout, seed=seed, clutter="low", queries=0)):
            if case.tags["noise"] == "realistic":
                frames.append(dataclasses.replace(case, feed=frozenset(), measure_detection=True))
    perception = Perception(load_config(None, ["detector.backend=depth_objects"]), eval_registry())
    summary = summarise(run_eval(frames, perception))
    located = summary["detection"]["located"]
    group = located["groups"]["realistic, low"]
    assert group["frames"] == 2 and group["objects"] > 0
    assert group["recall"] >= 0.8 and group["precision"] >= 0.8
    assert group["shape_accuracy"] is not None and group["shape_accuracy"] >= 0.7
    assert lookup(summary, "detection/located/groups/realistic, low/recall") == group["recall"]
    assert "Where the objects are" in to_markdown(summary)
    # class-aware, a shape label is the class of boxes only (a cup's "cylinder" is more
    # general): fewer objects count as found there
    assert summary["detection"]["recall"] < located["all"]["recall"]
