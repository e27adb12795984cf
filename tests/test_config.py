import pytest

from vlaskills.config import Config, load_config
from vlaskills.failures import ConfigError
from vlaskills.runtime import Perception


def test_default_config_loads_and_matches_dataclass_defaults():
    config = load_config()
    assert config.detector.backend == "mobilenet_ssd"
    assert config.detection == Config().detection
    assert config.pose == Config().pose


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
    assert config.detector.selected_params["providers"] == ["CUDAExecutionProvider"]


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
