"""Recipes: functions that build and return standard subtrees (py_trees' idioms style)."""

from __future__ import annotations

from collections.abc import Sequence

import py_trees

from .behaviours import FindObject, LocalizePose, ProposeGrasp, VerifyObject

__all__ = ["find_with_fallback", "find_with_relaxed_retry", "grasp_pipeline"]


def grasp_pipeline(
    namespace: str, query: str = "", verify: bool = True, max_opening: float = 0.0
) -> py_trees.composites.Sequence:
    """find → (verify) → localize → grasp; the first failing leaf fails the sequence."""
    children: list[py_trees.behaviour.Behaviour] = [FindObject("find", namespace, query)]
    if verify:
        children.append(VerifyObject("verify", namespace))
    children += [LocalizePose("localize", namespace), ProposeGrasp("grasp", namespace, max_opening)]
    return py_trees.composites.Sequence(
        "find, verify, localize, grasp", memory=True, children=children
    )


def find_with_relaxed_retry(
    namespace: str, query: str = "", thresholds: Sequence[float] = (0.35, 0.2)
) -> py_trees.composites.Selector:
    """Try FindObject at each score threshold in turn, strictest first."""
    attempts = [
        FindObject(f"find@{t:.2f}", namespace, query, (f"detection.score_threshold={t}",))
        for t in thresholds
    ]
    return py_trees.composites.Selector(
        "find, relaxing the threshold", memory=True, children=attempts
    )


def find_with_fallback(
    namespace: str, query: str = "", segmenters: Sequence[str] = ("u2netp", "grabcut")
) -> py_trees.composites.Selector:
    """Try FindObject with each segmenter backend in turn (e.g. learned, then classical)."""
    attempts = [
        FindObject(f"find[{s}]", namespace, query, (f"segmenter.backend={s}",)) for s in segmenters
    ]
    return py_trees.composites.Selector("find, falling back", memory=True, children=attempts)
