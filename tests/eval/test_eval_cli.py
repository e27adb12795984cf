"""`vlaskills eval` as a command: arguments, JSON on stdout, exit status, export round trip."""

import argparse
import json

import pytest

from vlaskills.cli import _common
from vlaskills.eval.cli import add_parser, run_command
from vlaskills.eval.scenes import SceneSpec, generate_scene
from vlaskills.eval.writer import write_dataset, write_manifest
from vlaskills.failures import InputError

pytestmark = pytest.mark.model


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="vlaskills")
    add_parser(parser.add_subparsers(dest="command"), _common)
    return parser.parse_args(["eval", *argv])


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, model_store):
    folder = tmp_path_factory.mktemp("tiny")
    frames = generate_scene(SceneSpec("shelf", 2, "medium", noise=("none", "realistic")))
    write_dataset(frames, folder, "tiny")
    return folder


def test_json_summary_and_export_round_trip(tiny, tmp_path, capsys):
    status = run_command(_args(str(tiny), "--json", "--export", str(tmp_path / "again")))
    first = json.loads(capsys.readouterr().out)
    assert status == 0 and first["ok"] and first["skill"] == "eval"
    result = first["result"]
    assert result["frames"] == 2 and result["queries"]["count"] > 10
    assert result["pose"]["by_noise"]["none"]["surface_error_mm"]["median"] < 0.5
    assert run_command(_args(str(tmp_path / "again"), "--json")) == 0
    second = json.loads(capsys.readouterr().out)["result"]
    for key in ("queries", "grounding", "grasp"):
        assert second[key] == result[key]
    assert second["pose"]["by_noise"] == result["pose"]["by_noise"]


def test_a_failed_threshold_exits_1_and_markdown_by_default(tiny, tmp_path, capsys):
    names = [p.name for p in sorted(tiny.iterdir()) if p.is_dir()]
    impossible = {"grounding/accuracy": {"min": 1.01}, "pose/by_noise/none/objects": {"min": 1}}
    write_manifest(tiny, "tiny", names, impossible)
    try:
        assert run_command(_args(str(tiny), "--only", "none")) == 1
        text = capsys.readouterr().out
        assert text.startswith("# vlaskills eval: tiny") and "| grounding/accuracy |" in text
        assert "False" in text and "True" in text
    finally:
        write_manifest(tiny, "tiny", names)


def test_feed_argument_is_checked(tiny):
    with pytest.raises(InputError, match="--feed"):
        run_command(_args(str(tiny), "--feed", "labels"))
