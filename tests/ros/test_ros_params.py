"""The node's parameters ↔ the vlaskills config, and the shipped ROS params YAML."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from vlaskills.config import Config, load_config, to_mapping
from vlaskills.failures import ConfigError
from vlaskills.ros.params import NODE_PARAMS, NodeSettings, config_overrides, config_param_specs

ROOT = Path(__file__).resolve().parents[2]


def flat(data, prefix=""):
    out = {}
    for key, value in data.items():
        if isinstance(value, dict):
            out.update(flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def test_every_scalar_config_key_is_a_parameter():
    config = load_config()
    names = {s.name for s in config_param_specs(config)}
    for key in flat(to_mapping(config)):
        section = key.split(".")[0]
        if section in ("detector", "segmenter", "text_matcher", "verifier"):
            continue  # roles: only <role>.backend; a backend's parameters via `overrides`
        assert key in names, key
    assert {"detector.backend", "segmenter.backend", "model_cache"} <= names
    assert not names & {p.name for p in NODE_PARAMS}  # no clash with the node's own


def test_parameters_rebuild_the_same_config():
    config = load_config()
    specs = config_param_specs(config)
    values = {s.name: s.default for s in specs}
    assert load_config(None, config_overrides(values, specs)) == config


def test_changed_parameters_and_overrides_reach_the_config():
    specs = config_param_specs(load_config())
    values = {s.name: s.default for s in specs}
    values["detection.score_threshold"] = 0.2
    values["frames.camera_translation"] = [0.1, 0.2, 0.3]
    values["frames.base_frame"] = "yes"  # a YAML-looking string stays a string
    values["overrides"] = ["detector.mobilenet_ssd.threads=1"]
    config = load_config(None, config_overrides(values, specs))
    assert config.detection.score_threshold == 0.2
    assert config.frames.camera_translation == (0.1, 0.2, 0.3)
    assert config.frames.base_frame == "yes"
    assert config.detector.params["mobilenet_ssd"]["threads"] == 1


def node_values(**changes):
    values = {p.name: p.default for p in NODE_PARAMS}
    values["overrides"] = []
    values.update(changes)
    return values


def test_node_settings_defaults():
    settings = NodeSettings.from_values(node_values())
    assert settings.slop == 0.02 and settings.max_rate == 10.0 and settings.inputs.depth_topic


@pytest.mark.parametrize(
    ("name", "value", "error"),
    [
        ("continuous.max_rate", 0.0, "continuous.max_rate"),
        ("sync.slop", -0.1, "sync.slop"),
        ("sync.queue_size", 0, "sync.queue_size"),
        ("record.storage", "bag", "record.storage"),
        ("color_topic", "", "color_topic"),
    ],
)
def test_bad_node_parameters(name, value, error):
    with pytest.raises(ConfigError, match=error):
        NodeSettings.from_values(node_values(**{name: value}))


def test_ros_params_yaml_lists_every_parameter_with_its_default():
    data = yaml.safe_load((ROOT / "config" / "ros_params.yaml").read_text())
    params = flat(data["vlaskills_node"]["ros__parameters"])
    specs = [*NODE_PARAMS, *config_param_specs(Config())]
    names = {s.name for s in specs}
    problems = [f"missing: {n}" for n in sorted(names - set(params))]
    problems += [f"not a parameter: {n}" for n in sorted(set(params) - names)]
    for spec in specs:
        default = [] if spec.string_array else spec.default
        if spec.name in params and params[spec.name] != default:
            problems.append(f"{spec.name}: {params[spec.name]!r}, the default is {default!r}")
    # a user's --params-file config/ros_params.yaml must run the default config
    assert not problems, "config/ros_params.yaml is stale:\n" + "\n".join(problems)
    assert params["detector.backend"] == load_config().detector.backend
