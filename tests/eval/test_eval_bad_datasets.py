"""A dataset that cannot be evaluated as written is a usage error (exit 2), never a quiet
run of zero frames or an "os.system" query scored as a miss (issue 11, item 14)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vlaskills.eval.dataset import load_dataset, query_skills
from vlaskills.failures import InputError

ROOT = Path(__file__).resolve().parents[2]
COFFEE = ROOT / "eval" / "real" / "coffee"  # the real scikit-image coffee photo, hand-labelled


def manifest(folder: Path, **entry) -> Path:
    generate = {"layout": "tabletop", "seeds": {"start": 0, "count": 1}, "noise": ["none"]}
    generate.update(entry)
    (folder / "dataset.json").write_text(json.dumps({"name": "bad", "generate": [generate]}))
    return folder


def coffee_with(folder: Path, *rows: dict) -> Path:
    frame = folder / "coffee"
    shutil.copytree(COFFEE, frame)
    (frame / "queries.json").write_text(json.dumps({"queries": list(rows)}))
    return folder


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ({"seeds": {"start": 0, "count": -5}}, "seeds.count"),
        ({"seeds": {"start": 0, "count": 0}}, "seeds.count"),
        ({"seeds": {"start": -1, "count": 2}}, "seeds.start"),
        ({"seeds": {"count": 2.5}}, "seeds.count"),
        ({"seeds": {"start": 0}}, "count"),
        ({"seeds": []}, "seeds"),
        ({"seeds": ["x"]}, "seeds[0]"),
        ({"queries": -2}, "queries"),
        ({"queries": "many"}, "queries"),
        ({"clutter": []}, "clutter"),
    ],
)
def test_bad_generate_entries_are_input_errors(tmp_path: Path, entry, message):
    with pytest.raises(InputError, match="bad 'generate' entry") as info:
        load_dataset(manifest(tmp_path, **entry))
    assert message in info.value.message


def test_a_good_generate_entry_still_loads(tmp_path: Path):
    dataset = load_dataset(manifest(tmp_path, seeds={"start": 3, "count": 2}, queries=0))
    assert [s.seed for s in dataset.scenes] == [3, 4] and dataset.scenes[0].queries == 0


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ({"query": "cup", "target": 1, "skill": "os.system"}, "'skill': expected one of"),
        ({"query": "cup", "target": 1, "skill": "verify_object"}, "'skill': expected one of"),
        ({"query": "cup", "failure": "NOT_FUOND"}, "unknown failure code"),
        ("cup", "expected an object"),
    ],
)
def test_bad_queries_are_refused_when_the_dataset_loads(tmp_path: Path, row, message):
    with pytest.raises(InputError, match="bad query") as info:
        load_dataset(coffee_with(tmp_path, row))
    assert message in info.value.message


def test_query_skills_are_the_ones_taking_a_query_alone():
    assert query_skills() == ("find_object", "ground_query", "localize_pose", "propose_grasp")


@pytest.mark.parametrize(
    "make",
    [
        lambda d: coffee_with(d, {"query": "cup", "target": 1, "skill": "os.system"}),
        lambda d: manifest(d, seeds={"start": 0, "count": -5}),
        lambda d: manifest(d, queries=-2),
    ],
)
def test_eval_command_exits_2_with_the_envelope(tmp_path: Path, make):
    dataset = make(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", "eval", str(dataset), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 2, (proc.stdout, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["ok"] is False and payload["skill"] == "eval"
    assert payload["failure"]["code"] == "INVALID_INPUT"
