"""The command line as a user runs it: a real subprocess, real files, JSON on stdout."""

from __future__ import annotations

import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

pytestmark = pytest.mark.model

COFFEE_CUP = [178, 18, 418, 305]
# hand label 6 (the motorcycle) of the native 741x500 Middlebury frame, scaled to 640x480
MOTORCYCLE = [93 * 640 / 741, 15 * 480 / 500, 683 * 640 / 741, 450 * 480 / 500]


def run(
    *args: str, env: dict[str, str] | None = None, timeout: float = 120
) -> tuple[int, dict | None, str]:
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", *args],
        capture_output=True,
        stdin=subprocess.DEVNULL,  # `serve` would otherwise wait for MCP messages
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    payload = None
    if "--json" in args:
        lines = proc.stdout.strip().splitlines()
        assert len(lines) == 1, proc.stdout  # exactly one object on stdout
        payload = json.loads(lines[0])
    return proc.returncode, payload, proc.stderr


def iou(a, b) -> float:
    from vlaskills.perception.boxes import box_iou

    return float(box_iou(np.array([a]), np.array([b]))[0, 0])


def test_find_coffee_cup_json_contract(samples: Path, tmp_path: Path):
    out = tmp_path / "annotated.png"
    code, payload, _ = run(
        "find",
        str(samples / "coffee.png"),
        "--query",
        "coffee cup",
        "--json",
        "--annotate",
        str(out),
    )
    assert code == 0 and payload["ok"] is True and payload["skill"] == "find_object"
    target = payload["result"]["target"]
    assert set(target) >= {"bbox", "score", "label", "query", "mask_area", "mask_centroid"}
    assert target["label"] == "cup" and iou(target["bbox"], COFFEE_CUP) >= 0.5
    assert {"model", "segment"} <= set(payload["timing_ms"])
    drawn = cv2.imread(str(out))
    original = cv2.imread(str(samples / "coffee.png"))
    assert drawn.shape == original.shape and np.abs(drawn.astype(int) - original).mean() > 1


def test_find_mug_uses_the_text_matcher(samples: Path):
    code, payload, _ = run("find", str(samples / "coffee.png"), "--query", "mug", "--json")
    assert code == 0
    assert iou(payload["result"]["target"]["bbox"], COFFEE_CUP) >= 0.5
    # WordNet: a mug is a cup, the harmonised label of Open Images Mug and COCO cup
    matches = [(m["label"], m["method"]) for m in payload["result"]["label_matches"]]
    assert matches == [("cup", "synonym")] and payload["result"]["target"]["label"] == "cup"


def test_not_found_exits_1_with_evidence_and_hints(samples: Path):
    code, payload, _ = run("find", str(samples / "astronaut.png"), "--query", "laptop", "--json")
    assert code == 1 and payload["ok"] is False
    failure = payload["failure"]
    assert failure["code"] == "NOT_FOUND"
    seen = [c["label"] for c in failure["evidence"]["candidates"]]
    assert seen[0] == "person" and "laptop" not in seen
    queries = [h["args"]["query"] for h in failure["hints"] if h["action"] == "change_query"]
    assert "person" in queries
    assert set(queries) <= set(seen)  # a suggested query is something in view
    for hint in failure["hints"]:  # another object than asked for is a marked substitute
        if hint["action"] == "change_query":
            assert hint["kind"] == "substitute" and hint["text"]


def test_a_relax_hint_is_rendered_as_the_set_flag_that_does_it(samples: Path):
    """At a strict threshold both fused members see the cup: the CLI prints the recovery
    with its --set flag, and that flag finds the cup."""
    strict = ("--set", "detection.score_threshold=0.7")
    code, _, err = run("find", str(samples / "coffee.png"), "--query", "cup", *strict)
    assert code == 1 and "LOW_CONFIDENCE" in err, err
    (line,) = [ln for ln in err.splitlines() if "hint: relax the score threshold" in ln]
    flag = line.rsplit("--set ", 1)[1].strip()
    assert flag.startswith("detection.score_threshold=0.")
    code, payload, _ = run("find", str(samples / "coffee.png"), "--query", "cup", *strict,
                           "--set", flag, "--json")  # fmt: skip
    assert code == 0 and payload["result"]["target"]["label"] == "cup"


def test_human_output_for_person(samples: Path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlaskills",
            "find",
            str(samples / "astronaut.png"),
            "--query",
            "person",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0 and proc.stdout.startswith("found person")


@pytest.mark.parametrize("depth_file", ["motorcycle_depth.png", "motorcycle_depth.npy"])
def test_localize_on_the_real_rgbd_frame(samples: Path, depth_file: str):
    code, payload, _ = run(
        "localize",
        str(samples / "motorcycle.png"),
        "--query",
        "motorcycle",
        "--depth",
        str(samples / depth_file),
        "--intrinsics",
        (samples / "intrinsics.txt").read_text(),
        "--json",
    )
    assert code == 0, payload
    target = payload["result"]["target"]
    assert target["label"] == "motorcycle" and iou(target["bbox"], MOTORCYCLE) >= 0.7
    pose = payload["result"]["target"]["pose"]
    assert 1.0 < pose["position"][2] < 5.0
    assert np.isclose(np.linalg.norm(pose["orientation"]), 1.0, atol=1e-3)
    assert pose["frame_id"] == "camera_color_optical_frame" and pose["points_used"] > 100


def _write(path: Path, data) -> Path:
    if isinstance(data, bytes):
        path.write_bytes(data)
    else:
        assert cv2.imwrite(str(path), data)
    return path


def _image_variants(tmp: Path, samples: Path) -> dict[str, Path]:
    bgr = cv2.imread(str(samples / "coffee.png"))
    return {
        "gray": _write(tmp / "gray.png", cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)),
        "rgba": _write(tmp / "rgba.png", cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)),
        "16bit": _write(tmp / "16bit.png", bgr.astype(np.uint16) * 257),
        "jpeg": _write(tmp / "coffee.jpg", bgr),
    }


@pytest.mark.parametrize("variant", ["gray", "rgba", "16bit", "jpeg"])
def test_unusual_images_are_converted_not_refused(samples: Path, tmp_path: Path, variant: str):
    path = _image_variants(tmp_path, samples)[variant]
    code, payload, _ = run("find", str(path), "--query", "coffee cup", "--json")
    assert code in (0, 1)  # a gray cup may be missed, but as a structured result
    if code == 0:
        assert iou(payload["result"]["target"]["bbox"], COFFEE_CUP) >= 0.5
    else:
        assert payload["failure"]["code"] in {"NOT_FOUND", "LOW_CONFIDENCE"}


def _bad_cases(tmp: Path, samples: Path) -> dict[str, tuple[list[str], int, str]]:
    image = str(samples / "coffee.png")
    k = "500,500,300,200"
    text = _write(tmp / "notes.png", b"this is not an image")
    empty = _write(tmp / "empty.png", b"")
    small_depth = _write(tmp / "small_depth.png", np.full((10, 10), 1000, np.uint16))
    zero_depth = _write(tmp / "zero_depth.png", np.zeros((400, 600), np.uint16))
    return {
        "missing file": (["find", str(tmp / "nope.png"), "--query", "cup"], 2, "INVALID_INPUT"),
        "directory": (["find", str(tmp), "--query", "cup"], 2, "INVALID_INPUT"),
        "not an image": (["find", str(text), "--query", "cup"], 2, "INVALID_INPUT"),
        "zero-size file": (["find", str(empty), "--query", "cup"], 2, "INVALID_INPUT"),
        "empty query": (["find", image, "--query", ""], 2, "INVALID_INPUT"),
        "whitespace query": (["find", image, "--query", "   "], 2, "INVALID_INPUT"),
        "depth size": (
            ["find", image, "--query", "cup", "--depth", str(small_depth), "--intrinsics", k],
            2,
            "INVALID_INPUT",
        ),
        "depth without intrinsics": (
            ["find", image, "--query", "cup", "--depth", str(zero_depth)],
            2,
            "NO_CAMERA_INFO",
        ),
        "all-invalid depth": (
            [
                "localize",
                image,
                "--query",
                "coffee cup",
                "--depth",
                str(zero_depth),
                "--intrinsics",
                k,
            ],
            1,
            "DEPTH_INVALID",
        ),
        "malformed intrinsics": (
            [
                "find",
                image,
                "--query",
                "cup",
                "--depth",
                str(zero_depth),
                "--intrinsics",
                "500,abc",
            ],
            2,
            "INVALID_INPUT",
        ),
        "negative focal length": (
            [
                "find",
                image,
                "--query",
                "cup",
                "--depth",
                str(zero_depth),
                "--intrinsics=-5,500,300,200",
            ],
            2,
            "INVALID_INPUT",
        ),
        "unknown --set key": (
            ["find", image, "--query", "cup", "--set", "detection.bogus=1"],
            2,
            "INVALID_INPUT",
        ),
        "bad --set value": (
            ["find", image, "--query", "cup", "--set", "detection.score_threshold=high"],
            2,
            "INVALID_INPUT",
        ),
        "huge query": (["find", image, "--query", "cup " * 200], 2, "INVALID_INPUT"),
        # read as "any object", these found the coffee cup with ok: true
        "control characters": (["find", image, "--query", "\x01\x02\x03"], 2, "INVALID_INPUT"),
        "no noun": (["find", image, "--query", "the"], 2, "INVALID_INPUT"),
        "no noun, verify": (["verify", image, "--query", "the red one"], 2, "INVALID_INPUT"),
        "box outside the image": (
            ["verify", image, "--query", "red cup", "--box=1000,1000,1200,1300"],
            2,
            "INVALID_INPUT",
        ),
        "infinite box": (
            ["verify", image, "--query", "cup", "--box=0,0,inf,inf"],
            2,
            "INVALID_INPUT",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing file",
        "directory",
        "not an image",
        "zero-size file",
        "empty query",
        "whitespace query",
        "depth size",
        "depth without intrinsics",
        "all-invalid depth",
        "malformed intrinsics",
        "negative focal length",
        "unknown --set key",
        "bad --set value",
        "huge query",
        "control characters",
        "no noun",
        "no noun, verify",
        "box outside the image",
        "infinite box",
    ],
)
def test_bad_input_is_a_structured_failure(samples: Path, tmp_path: Path, case: str):
    args, expected_code, failure_code = _bad_cases(tmp_path, samples)[case]
    code, payload, _ = run(*args, "--json")
    assert code == expected_code, payload
    assert payload["ok"] is False and payload["failure"]["code"] == failure_code
    assert payload["failure"]["message"]


def test_usage_error_with_json_still_prints_one_object(samples: Path):
    code, payload, _ = run("find", str(samples / "coffee.png"), "--json")  # no --query
    assert code == 2 and payload["failure"]["code"] == "INVALID_INPUT"
    assert "--query" in payload["failure"]["message"]


def test_usage_errors_exit_2_without_traceback(samples: Path):
    for args in (
        ["find", str(samples / "coffee.png")],
        ["nonsense"],
        ["localize", "x.png", "--query", "cup"],
    ):
        code, _, stderr = run(*args)
        assert code == 2 and "usage:" in stderr


def test_corrupt_model_is_reported_with_the_fix(samples: Path, tmp_path: Path, model_store):
    import shutil

    cache = tmp_path / "cache"
    # the default detector fuses NanoDet and the SSD: both in the cache, the SSD corrupt
    for name in ("nanodet_coco", "ssd_mobilenetv2_oidv4"):
        shutil.copytree(model_store.folder(name), cache / name)
    onnx = cache / "ssd_mobilenetv2_oidv4" / "ssd_mobilenetv2_oidv4.onnx"
    data = bytearray(onnx.read_bytes())
    data[len(data) // 2] ^= 0xFF
    onnx.write_bytes(bytes(data))
    code, payload, _ = run(
        "find",
        str(samples / "coffee.png"),
        "--query",
        "cup",
        "--json",
        env={"VLASKILLS_MODEL_CACHE": str(cache)},
    )
    assert code == 1
    failure = payload["failure"]
    assert failure["code"] == "BACKEND_UNAVAILABLE" and "sha256" in failure["message"]
    assert failure["hints"][0]["action"] == "fix_setup"
    assert failure["hints"][0]["args"] == {
        "command": "vlaskills models pull ssd_mobilenetv2_oidv4 --force"
    }


def test_verify_passes_only_what_it_checked(samples: Path):
    image = str(samples / "coffee.png")
    # a 10x10 box of table top: this passed as "detector label", probability 1, margin 0
    # ('giraffe' is a COCO label of the fused detector now: 'xylophone' is in no label set)
    code, payload, _ = run(
        "verify", image, "--query", "blue xylophone", "--box=0,0,10,10", "--json"
    )
    assert code == 1 and payload["ok"] is False
    assert payload["failure"]["code"] in ("VERIFICATION_FAILED", "BACKEND_UNAVAILABLE")
    assert any("xylophone" in w for w in payload["failure"]["evidence"]["unchecked"])
    code, payload, _ = run("verify", image, "--query", "giraffe", "--box=0,0,10,10", "--json")
    assert code == 1 and payload["failure"]["code"] == "VERIFICATION_FAILED"
    code, payload, _ = run("verify", image, "--query", "blue cup", "--json")
    assert code == 1 and payload["failure"]["code"] == "VERIFICATION_FAILED"
    code, payload, _ = run("verify", image, "--query", "red cup", "--json")
    assert code == 0 and payload["result"]["verification"]["passed"] is True
    scores = payload["result"]["verification"]["scores"]
    assert scores["red cup"] > scores["blue cup"] and scores["cup (re-detected)"] > 0.5
    code, payload, _ = run("verify", image, "--query", "mug", "--box=178,18,418,305", "--json")
    assert code == 0 and payload["result"]["verification"]["passed"] is True


def test_verify_prints_a_result_with_one_score(tmp_path: Path):
    from skimage import data

    image = tmp_path / "chelsea.png"
    cv2.imwrite(str(image), data.chelsea()[:, :, ::-1])  # was BACKEND_ERROR StopIteration
    proc = subprocess.run(
        [sys.executable, "-m", "vlaskills", "verify", str(image), "--query", "the cat"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("verified 'the cat' on cat") and "re-detection" in proc.stdout


def _special_files(tmp: Path) -> dict[str, Path]:
    fifo = tmp / "camera.fifo"
    os.mkfifo(fifo)
    huge = tmp / "huge.png"
    with huge.open("wb") as handle:  # sparse: no disk is used
        handle.truncate(128 * 1024 * 1024 + 1)
    return {"fifo": fifo, "huge": huge, "zero": Path("/dev/zero")}


@pytest.mark.parametrize(
    ("where", "special"),
    [
        ("image", "fifo"),
        ("image", "zero"),
        ("image", "huge"),
        ("depth", "fifo"),
        ("config", "fifo"),
        ("config", "zero"),
        ("tree spec", "fifo"),
        ("tree image", "fifo"),
    ],
)
def test_special_files_are_refused_not_read(samples: Path, tmp_path: Path, where, special):
    path = str(_special_files(tmp_path)[special])
    image, spec = str(samples / "coffee.png"), "config/trees/grasp_object.yaml"
    args = {
        "image": ["find", path, "--query", "cup"],
        "depth": ["find", image, "--query", "cup", "--depth", path, "--intrinsics", "5,5,3,2"],
        "config": ["find", image, "--query", "cup", "--config", path],
        "tree spec": ["tree", "run", path, "--image", image, "--query", "cup"],
        "tree image": ["tree", "run", spec, "--image", path, "--query", "cup"],
    }[where]
    code, payload, _ = run(*args, "--json", timeout=60)  # a blocked read was a hang
    assert code == 2 and payload["failure"]["code"] == "INVALID_INPUT"
    assert path in payload["failure"]["message"]
    if special == "huge":  # refused by its size, before a byte is read
        assert "at most 134217728" in payload["failure"]["message"]


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_serve_call_timeout_must_be_positive(value: str):
    code, payload, _ = run("serve", f"--call-timeout={value}", "--json", timeout=60)
    assert code == 2 and "--call-timeout" in payload["failure"]["message"]


def test_a_reader_that_leaves_early_gets_no_traceback(samples: Path):
    """`find ... --json | head -c 1`: the JSON (12 kB here, with every weak candidate) is
    larger than the pipe (shrunk to one 4 kB page), so the write is cut mid-way."""
    read_end, write_end = os.pipe()
    fcntl.fcntl(write_end, fcntl.F_SETPIPE_SZ, 4096)
    lots = [
        "detector.mobilenet_ssd.candidate_threshold=0.01",
        "detection.evidence_threshold=0.01",
        "detection.score_threshold=0.01",
        "detection.max_detections=100",
        "segmenter.backend=box",
    ]
    command = [sys.executable, "-m", "vlaskills", "find", str(samples / "motorcycle.png")]
    command += ["--query", "any object", "--json", *[f"--set={s}" for s in lots]]
    proc = subprocess.Popen(command, stdout=write_end, stderr=subprocess.PIPE, text=True)
    os.close(write_end)
    first = os.read(read_end, 1)
    os.close(read_end)
    _, stderr = proc.communicate(timeout=120)
    assert first == b"{"
    assert "Traceback" not in stderr and "BrokenPipe" not in stderr, stderr
    assert proc.returncode == 1
