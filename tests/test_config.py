import dataclasses

import pytest

from vlaskills.backends import Role
from vlaskills.config import Config, RoleConfig, load_config
from vlaskills.failures import ConfigError
from vlaskills.plugins import Registry
from vlaskills.runtime import Perception


def test_default_config_loads_and_matches_dataclass_defaults():
    """config/default.yaml and ``Config()`` agree on every section and on every role's
    backend (the fused NanoDet + SSD detector, u2netp, minilm, color)."""
    config, defaults = load_config(), Config()
    assert config.detector.backend == "fusion"
    assert config.segmenter.backend == "u2netp"
    for f in dataclasses.fields(Config):
        loaded, default = getattr(config, f.name), getattr(defaults, f.name)
        if isinstance(default, RoleConfig):
            assert loaded.backend == default.backend, f.name
        else:
            assert loaded == default, f.name
    assert config.detection.score_threshold == 0.3


def test_default_yaml_backend_sections_are_valid_and_complete():
    """Every per-backend section of default.yaml names a registered backend of its role,
    builds its params dataclass, and the selected backend's section is not empty."""
    config, registry = load_config(), Registry.discover()
    for role in Role:
        section = config.role(role.value)
        registry.params_for(role, section)  # every section builds (unknown keys, types)
        for name in section.params:
            assert registry.get(role, name).name == name
    fusion = registry.params_for(Role.DETECTOR, config.detector)
    assert fusion.members == ("nanodet", "mobilenet_ssd")
    assert set(fusion.calibration) == set(fusion.members)  # every member Platt-calibrated


def test_default_yaml_backend_params_equal_the_params_dataclass_defaults():
    """``Perception(Config())`` must run the same backends as ``Perception(load_config())``:
    each backend section of default.yaml builds the same params as an empty section."""
    config, registry = load_config(), Registry.discover()
    differ = []
    for role in Role:
        section = config.role(role.value)
        for name, values in section.params.items():
            from_yaml = registry.params_for(role, RoleConfig(name, {name: values}))
            bare = registry.params_for(role, RoleConfig(name))
            if from_yaml != bare:
                differ.append(f"{role.value}.{name}: {from_yaml} != {bare}")
    assert not differ, differ


def test_overrides_are_typed_yaml_scalars():
    config = load_config(
        overrides=[
            "detection.score_threshold=0.5",
            "pose.min_points=10",
            "detector.mobilenet_ssd.providers=[CUDAExecutionProvider]",
        ]
    )
    assert config.detection.score_threshold == 0.5
    assert config.pose.min_points == 10
    # a fusion member's section: the member reads it when the fusion builds it
    assert config.detector.backend == "fusion"
    assert config.detector.params["mobilenet_ssd"]["providers"] == ["CUDAExecutionProvider"]
    ssd = RoleConfig("mobilenet_ssd", config.detector.params)
    params = Registry.discover().params_for(Role.DETECTOR, ssd)
    assert params.providers == ("CUDAExecutionProvider",)
    assert config.detector.params["nanodet"]["providers"] == ["CPUExecutionProvider"]


@pytest.mark.parametrize(
    ("overrides", "names"),
    [
        (["detection.bogus=1"], "detection.bogus"),
        (["nonsense=1"], "nonsense"),
        (["detection.score_threshold=high"], "detection.score_threshold"),
        (["pose.min_points=2.5"], "pose.min_points"),
        (["detection"], "key=value"),
        (["detection.score_threshold.x=1"], "not a section"),
    ],
)
def test_bad_keys_and_values_name_the_key(overrides, names):
    with pytest.raises(ConfigError, match=names.replace(".", r"\.")):
        load_config(overrides=overrides)


@pytest.mark.parametrize(
    ("overrides", "names"),
    [
        (["detector.mobilenet_ssd.bogus=1"], "detector.mobilenet_ssd.bogus"),
        (["segmenter.u2netp.threshold=yes"], "segmenter.u2netp.threshold"),
        (["segmenter.grabcut.iterations=x"], "segmenter.grabcut.iterations"),
        (["detector.backend=nope"], "detector.backend"),
        (["segmenter.box.x=1"], "segmenter.box.x"),
        (["segmenter.nonsense.x=1"], "segmenter.nonsense"),
    ],
)
def test_backend_params_are_validated_before_anything_loads(overrides, names):
    with pytest.raises(ConfigError, match=names.replace(".", r"\.")):
        Perception(load_config(overrides=overrides))


def test_switching_backend_keeps_other_backends_settings():
    config = load_config(overrides=["segmenter.backend=grabcut"])
    assert Perception(config).backend("segmenter").params.iterations == 3
    assert config.segmenter.params["u2netp"]["threshold"] == 0.5


def test_config_file_errors(tmp_path):
    missing = tmp_path / "none.yaml"
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(missing)
    bad = tmp_path / "bad.yaml"
    bad.write_text("detector: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    custom = tmp_path / "cpu.yaml"
    custom.write_text("segmenter:\n  backend: grabcut\n")
    assert load_config(custom).segmenter.backend == "grabcut"
