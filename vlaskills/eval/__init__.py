"""Evaluation: ground-truth RGB-D scenes, a dataset format, metrics, reports, ``vlaskills eval``.

Quick start::

    from vlaskills.eval import load_dataset, run_eval, summarise, eval_registry
    from vlaskills.runtime import Perception

    dataset = load_dataset("eval/")                  # seeds + real-image cases
    run = run_eval(dataset.frames(), Perception(registry=eval_registry()))
    print(summarise(run, dataset.thresholds)["grounding"]["accuracy"])

Modules: :mod:`.raycast`, :mod:`.render`, :mod:`.noise` and :mod:`.scenes`
generate frames; :mod:`.queries` states their expected answers; :mod:`.cases`,
:mod:`.coco`, :mod:`.dataset` and :mod:`.writer` hold, read and write them; :mod:`.feed` puts
ground truth into the pipeline; :mod:`.centre` fits shape-aware centres;
:mod:`.metrics`, :mod:`.runner`, :mod:`.report` and :mod:`.plots` measure and
report. Names are imported lazily, so ``import vlaskills.eval`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "Dataset",
    "DepthNoise",
    "EvalFrame",
    "EvalRun",
    "ObjectTruth",
    "PoseTruth",
    "QueryCase",
    "SceneSpec",
    "eval_registry",
    "generate_scene",
    "load_dataset",
    "run_eval",
    "summarise",
    "write_dataset",
    "write_frame",
    "write_report",
]

_HOME = {
    "Dataset": "dataset",
    "DepthNoise": "noise",
    "EvalFrame": "cases",
    "EvalRun": "runner",
    "ObjectTruth": "cases",
    "PoseTruth": "cases",
    "QueryCase": "cases",
    "SceneSpec": "scenes",
    "eval_registry": "feed",
    "generate_scene": "scenes",
    "load_dataset": "dataset",
    "run_eval": "runner",
    "summarise": "report",
    "write_dataset": "writer",
    "write_frame": "writer",
    "write_report": "report",
}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'vlaskills.eval' has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
