"""Parameter documentation is written once, in the config's field metadata, and generated
everywhere else: config/default.yaml's comments and the ROS parameter descriptors."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from vlaskills.config import Config, RoleConfig, default_config_path, field_help, to_mapping
from vlaskills.config_yaml import render, scalar
from vlaskills.ros.params import config_param_specs

ROOT = Path(__file__).resolve().parent.parent
DEFAULTS = Config()
SECTIONS = {  # the core's sections (the roles' are the backends' params)
    f.name: type(getattr(DEFAULTS, f.name))
    for f in dataclasses.fields(Config)
    if dataclasses.is_dataclass(getattr(DEFAULTS, f.name))
    and not isinstance(getattr(DEFAULTS, f.name), RoleConfig)
}


def test_the_committed_default_yaml_is_its_generated_form():
    text = default_config_path().read_text()
    assert render(yaml.safe_load(text)) == text, "run scripts/render_default_config.py"
    script = ROOT / "scripts" / "render_default_config.py"
    proc = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_the_default_yaml_holds_the_code_defaults_of_every_core_section():
    data = yaml.safe_load(default_config_path().read_text())
    defaults = to_mapping(DEFAULTS)
    for name in SECTIONS:
        assert data[name] == defaults[name], name


@pytest.mark.parametrize("section", SECTIONS.values(), ids=lambda s: s.__name__)
def test_every_core_field_says_what_it_means(section):
    for f in dataclasses.fields(section):
        assert field_help(section, f.name), f"{section.__name__}.{f.name} declares no help"
    assert section.__doc__, f"{section.__name__}: the docstring is the section's comment"


def test_a_comment_is_the_fields_help_and_unit():
    text = default_config_path().read_text()
    assert "  max_depth: 10.0                 # farther objects are OUT_OF_RANGE (m)\n" in text
    assert "# Depth filtering and fitting parameters for 6D pose from mask + depth\npose:\n" in text
    # a role's backend line carries the registered backend's description
    assert "  backend: u2netp                 # U^2-Net-p salient-object mask" in text


def test_the_ros_descriptors_read_the_same_metadata():
    specs = {s.name: s.description for s in config_param_specs(DEFAULTS)}
    assert specs["pose.max_depth"].startswith("farther objects are OUT_OF_RANGE (m); a number")
    assert specs["grasp.max_reach"].startswith(field_help(type(DEFAULTS.grasp), "max_reach"))
    assert specs["detector.backend"] == field_help(Config, "detector")
    assert not [k for k, d in specs.items() if "see config/default.yaml" in d]


@pytest.mark.parametrize(
    "value",
    ["fusion", "", "true", "a b", "base_link", "x: y", 0.1, -0.7, 20000, 300.0, True, None,
     [1.35, -0.7], ["CPUExecutionProvider"], [0.0, 0.0, 0.0, 1.0]],
)  # fmt: skip
def test_a_written_scalar_reads_back_as_the_same_value(value):
    assert yaml.safe_load(f"k: {scalar(value)}")["k"] == value
