"""The public surface: ``from vlaskills import ...`` for everything a Python caller needs."""

from __future__ import annotations

import subprocess
import sys

import pytest

import vlaskills

EXPORTED = {
    # skills, and running one by name
    "find_object", "ground_query", "localize_pose", "verify_object", "propose_grasp",
    "run_skill", "SKILLS",
    # their results
    "FindResult", "FoundObject", "Grounding", "Localization", "Verification", "Grasp",
    "GraspPlan", "VerifiedObject",
    # inputs and the runtime
    "Perception", "Frame", "CameraIntrinsics", "load_frame", "Config", "load_config",
    "RunContext",
    # data types
    "Detections", "Pose6D", "TextMatch",
    # failures and hints
    "SkillFailure", "FailureCode", "Hint", "HintAction", "VlaskillsError", "ConfigError",
    "InputError", "BackendError", "ModelMissingError",
    # plugin authors
    "Role", "Detector", "Segmenter", "Verifier", "TextMatcher", "hookimpl",
    "__version__",
}  # fmt: skip


def test_all_lists_exactly_the_public_names():
    assert set(vlaskills.__all__) == EXPORTED
    assert len(vlaskills.__all__) == len(EXPORTED)  # no duplicates
    assert set(dir(vlaskills)) >= EXPORTED


@pytest.mark.parametrize("name", sorted(EXPORTED))
def test_every_exported_name_resolves(name):
    assert getattr(vlaskills, name) is not None


def test_the_skills_are_the_functions_the_faces_run():
    from vlaskills.skills.find_object import find_object
    from vlaskills.skills.registry import SKILLS, run_skill

    assert vlaskills.find_object is find_object and vlaskills.run_skill is run_skill
    assert {"find_object", "localize_pose", "verify_object", "propose_grasp"} <= set(SKILLS)


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'find_objects'"):
        vlaskills.find_objects  # noqa: B018


def test_importing_the_package_does_not_import_the_skills():
    code = (
        "import sys, vlaskills; "
        "print(sorted(m for m in sys.modules if m.startswith('vlaskills.skills')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
