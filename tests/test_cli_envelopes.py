"""Every ``--json`` command prints the DESIGN.md envelope, and ``models check`` does not call
the SSD file a YOLO export (issue 11, item 13). Real subprocesses on the real model files."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from vlaskills.model_check import check_model, format_report
from vlaskills.models import ModelStore
from vlaskills.serving import CONTRACT_VERSION, EXIT_USAGE

pytestmark = pytest.mark.model

SSD = ("ssd_mobilenetv2_oidv4", "ssd_mobilenetv2_oidv4.onnx")
YOLO = ("yolov8n_nudenet_320", "320n.onnx")


def run_json(*args: str) -> tuple[int, dict]:
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, proc.stdout  # one object on stdout
    payload = json.loads(lines[0])
    assert set(payload) >= {"ok", "skill"} and isinstance(payload["ok"], bool)
    assert ("result" in payload) is payload["ok"] and ("failure" in payload) is not payload["ok"]
    assert payload["contract_version"] == CONTRACT_VERSION  # one builder: jsonio.envelope
    return proc.returncode, payload


def test_a_usage_error_is_the_envelope_too():
    code, payload = run_json("find", "photo.png", "--query", "cup", "--no-such-option")
    assert code == EXIT_USAGE and payload["skill"] == "find_object"
    assert payload["failure"]["code"] == "INVALID_INPUT"
    assert "--no-such-option" in payload["failure"]["message"]
    assert payload["failure"]["hints"][0]["text"] == "see --help"


def test_plugins_json_is_the_envelope():
    code, payload = run_json("plugins")
    assert code == 0 and payload["ok"] is True and payload["skill"] == "plugins"
    assert {r["name"] for r in payload["result"]["backends"]} >= {"mobilenet_ssd", "box"}
    assert payload["result"]["problems"] == []


def test_models_list_json_is_the_envelope():
    code, payload = run_json("models", "list")
    assert code == 0 and payload["ok"] is True and payload["skill"] == "models"
    assert "ssd_mobilenetv2_oidv4" in {r["name"] for r in payload["result"]["models"]}


def test_models_check_json_is_the_envelope_and_names_the_ssd(model_store: ModelStore):
    ssd = str(model_store.require(SSD[0]) / SSD[1])
    code, payload = run_json("models", "check", ssd, "--role", "detector")
    assert code == 0 and payload["ok"] is True and payload["skill"] == "models"
    assert payload["result"]["signature"] == "mobilenet_ssd"  # not yolo_onnx

    code, payload = run_json("models", "check", ssd, "--role", "yolo_onnx")
    assert code == 1 and payload["ok"] is False
    failure = payload["failure"]
    assert failure["code"] == "VERIFICATION_FAILED" and "mobilenet_ssd" in failure["message"]
    assert failure["evidence"]["signature"] == "yolo_onnx" and failure["hints"]


@pytest.mark.parametrize(
    ("model", "role", "signature", "ok"),
    [
        (SSD, "detector", "mobilenet_ssd", True),
        (SSD, "yolo_onnx", "yolo_onnx", False),
        (YOLO, "detector", "yolo_onnx", True),
        (YOLO, "yolo_onnx", "yolo_onnx", True),
    ],
)
def test_an_exact_match_of_a_loose_signature_does_not_win(
    model_store: ModelStore, model, role, signature, ok
):
    report = check_model(model_store.require(model[0]) / model[1], role)
    assert (report.signature, report.ok) == (signature, ok), format_report(report)
