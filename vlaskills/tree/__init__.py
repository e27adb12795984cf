"""Behaviour trees of skills: py_trees behaviours, subtree recipes, YAML specs, a runner."""

from .behaviours import FindObject, GroundQuery, LocalizePose, ProposeGrasp, VerifyObject
from .idioms import find_with_fallback, find_with_relaxed_retry, grasp_pipeline
from .runner import TreeOutcome, run_tree
from .spec import TreeSpec, build_tree, load_spec

__all__ = [
    "FindObject",
    "GroundQuery",
    "LocalizePose",
    "ProposeGrasp",
    "TreeOutcome",
    "TreeSpec",
    "VerifyObject",
    "build_tree",
    "find_with_fallback",
    "find_with_relaxed_retry",
    "grasp_pipeline",
    "load_spec",
    "run_tree",
]
