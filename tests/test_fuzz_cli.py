"""Property-based fuzzing of the command line as real subprocesses (issue 11).

Each generated case runs ``python -m vlaskills find|localize|verify|tree run ... --json``
with generated image/depth/config paths (good files, missing ones, a directory, a FIFO,
/dev/zero, an empty or a text file named .png, a zip named .npy, a binary or deeply
nested YAML, a symlink loop, a 5,000-character path), queries, ``--set`` overrides (in
and outside their ranges), ``--box``, ``--intrinsics`` and ``--depth-scale`` values.

The contract, for every case:

- it ends before a deadline (no hang: the subprocess is killed after ``DEADLINE`` s);
- exit status 0, 1 or 2 only, and exactly one JSON object on stdout, the envelope:
  ``ok`` true with exit 0; a failure with exit 1, or INVALID_INPUT with exit 2;
- never BACKEND_ERROR (an "internal error") and no "Traceback" on stderr;
- a long value (query, path, --set value, --intrinsics) is never echoed in full.

About 60 cases (each ≈ 0.4–1.5 s, a process start and, for good input, a model load);
``VLASKILLS_FUZZ_SCALE=10`` runs ten times more, ``VLASKILLS_FUZZ_SEED`` fixes the seed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("hypothesis")

from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from test_fuzz_api import NOT_PER_CALL, SCALE, SEED, floats, override, texts

pytestmark = [pytest.mark.slow, pytest.mark.model]

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = 60 * SCALE
DEADLINE = 90.0  # seconds: far above a model load on 2 loaded cores; a hang reaches it
LONG = 1_000  # a value this long must never come back whole
FACE = "CLI (subprocesses)"


@pytest.fixture(scope="module")
def files(samples: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """Paths to hand the CLI: good ones and every kind of bad one."""
    d = tmp_path_factory.mktemp("cli_fuzz")
    (d / "empty.png").write_bytes(b"")
    (d / "text.png").write_text("not an image\n")
    (d / "folder").mkdir()
    os.mkfifo(d / "fifo.png")
    with zipfile.ZipFile(d / "archive.npy", "w") as z:
        z.writestr("a.npy", b"\x93NUMPY")
    (d / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (d / "deep.yaml").write_text("[" * 5000 + "]" * 5000)
    (d / "tags.yaml").write_text("detection: !!python/object/apply:os.system ['true']\n")
    (d / "loop.png").symlink_to(d / "loop.png")
    return {
        "coffee": str(samples / "coffee.png"),
        "motorcycle": str(samples / "motorcycle.png"),
        "depth_png": str(samples / "motorcycle_depth.png"),
        "depth_npy": str(samples / "motorcycle_depth.npy"),
        "missing": str(d / "missing.png"),
        "empty": str(d / "empty.png"),
        "text": str(d / "text.png"),
        "folder": str(d / "folder"),
        "fifo": str(d / "fifo.png"),
        "zip": str(d / "archive.npy"),
        "binary_yaml": str(d / "binary.yaml"),
        "deep_yaml": str(d / "deep.yaml"),
        "tags_yaml": str(d / "tags.yaml"),
        "loop": str(d / "loop.png"),
        "zero": "/dev/zero",
        "null": "/dev/null",
        "long": str(d / ("x" * 5_000)),
        "tree": str(ROOT / "config" / "trees" / "find_and_localize.yaml"),
        "intrinsics": (samples / "intrinsics.txt").read_text().strip(),
    }


def _clean(text: str) -> str:
    """argv cannot carry NUL or lone surrogates; everything else goes through."""
    return "".join(c for c in text if c != "\x00" and not 0xD800 <= ord(c) <= 0xDFFF)


IMAGES = ["coffee", "coffee", "motorcycle", "missing", "empty", "text", "folder", "fifo",
          "zip", "loop", "zero", "null", "long"]  # fmt: skip
DEPTHS = ["depth_png", "depth_npy", "depth_npy", "zip", "text", "fifo", "zero", "coffee", "long"]
CONFIGS = ["binary_yaml", "deep_yaml", "tags_yaml", "fifo", "folder", "missing", "long", "zero"]
number_text = st.one_of(floats.map(repr), st.sampled_from(["nan", "inf", "-0", "1e999", "x", ""]))
quads = st.one_of(
    st.lists(number_text, min_size=0, max_size=6).map(",".join),
    st.sampled_from(["0,0,10,10", "178,18,418,305", "5,5,1,1", "0,0,inf,inf", ",,,", "1e308," * 3]),
    st.just(",".join(["1"] * 2_000)),
)
cli_texts = st.one_of(texts, st.just("cup " * 500)).map(_clean)


@st.composite
def command_lines(draw: Any, files: dict[str, str]) -> list[str]:
    """A well-formed command line with zero to three of its parts made bad."""
    command = draw(st.sampled_from(["find", "find", "localize", "verify", "tree"]))
    parts = ["image", "query", "depth", "scale", "intrinsics", "box", "set", "config", "spec"]
    bad = set(draw(st.lists(st.sampled_from(parts), max_size=3, unique=True)))
    rgbd = command == "localize" or draw(st.booleans())
    image = files["motorcycle" if rgbd else "coffee"]
    if "image" in bad:
        image = files[draw(st.sampled_from(IMAGES))]
    query = draw(st.sampled_from(["motorcycle", "the motorcycle", "cup", "the red cup", "mug"]))
    if "query" in bad:
        query = draw(cli_texts)
    if command == "tree":
        spec = files[draw(st.sampled_from(CONFIGS))] if "spec" in bad else files["tree"]
        argv = ["tree", "run", spec, "--image", image, "--query", query]
        if draw(st.integers(0, 3)) == 0:
            argv.append(f"--timeout={draw(number_text)}")
    else:
        argv = [command, image, f"--query={query}"]
    if command != "verify" and (rgbd or "depth" in bad):
        depth = files[draw(st.sampled_from(DEPTHS))] if "depth" in bad else files["depth_png"]
        argv += ["--depth", depth]
        if "scale" in bad:
            argv.append(f"--depth-scale={draw(number_text)}")
        intrinsics = draw(quads) if "intrinsics" in bad else files["intrinsics"]
        argv.append(f"--intrinsics={intrinsics}")
    if command == "verify" and ("box" in bad or draw(st.booleans())):
        box = draw(quads) if "box" in bad else "178,18,418,305"
        argv.append(f"--box={box}")
    if "set" in bad:
        for item in draw(
            st.lists(st.one_of(override(), st.sampled_from(NOT_PER_CALL)), min_size=1, max_size=2)
        ):
            argv.append(f"--set={_clean(item)}")
    elif draw(st.booleans()):
        argv.append(f"--set={draw(override())}")  # in range or out of it
    if "config" in bad:
        argv += ["--config", files[draw(st.sampled_from(CONFIGS))]]
    argv.append("--json")
    return argv


def _one_object(stdout: str) -> dict[str, Any]:
    decoder = json.JSONDecoder()
    text = stdout.lstrip()
    obj, end = decoder.raw_decode(text)
    assert not text[end:].strip(), f"more than one JSON object on stdout: {text[end:][:200]!r}"
    assert isinstance(obj, dict), obj
    return obj


@pytest.fixture(scope="module")
def tally(fuzz_tally: Any):
    start = time.perf_counter()
    yield fuzz_tally
    fuzz_tally.timed(FACE, time.perf_counter() - start, SEED)


def test_cli_answers_one_envelope_on_generated_command_lines(files, tally):
    @seed(SEED)
    @settings(
        max_examples=EXAMPLES,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(argv=command_lines(files))
    def case(argv: list[str]) -> None:
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "vlaskills", *argv],
                capture_output=True,
                text=True,
                errors="replace",
                timeout=DEADLINE,
                cwd=ROOT,
                stdin=subprocess.DEVNULL,
            )
        except subprocess.TimeoutExpired:
            pytest.fail(f"hang: no answer within {DEADLINE:.0f} s: {_shown(argv)}")
        shown = _shown(argv)
        assert proc.returncode in (0, 1, 2), (proc.returncode, shown, proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr, (shown, proc.stderr[-3000:])
        envelope = _one_object(proc.stdout)
        assert envelope["ok"] is (proc.returncode == 0), (shown, proc.returncode, envelope)
        if not envelope["ok"]:
            code = envelope["failure"]["code"]
            assert code != "BACKEND_ERROR", (shown, envelope["failure"]["message"][:500])
            assert (code == "INVALID_INPUT") is (proc.returncode == 2), (
                shown,
                proc.returncode,
                code,
            )
            tally.record(FACE, f"exit {proc.returncode} {code}")
        else:
            tally.record(FACE, f"exit 0 {envelope['skill']}")
        for arg in argv:
            value = arg.partition("=")[2] if arg.startswith("--") else arg
            if len(value) >= LONG:  # a capped quote is fine; the first LONG characters are not
                assert value[:LONG] not in proc.stdout + proc.stderr, f"echoed: {shown}"

    case()


def _shown(argv: list[str]) -> str:
    return " ".join(a if len(a) < 120 else f"{a[:60]}...({len(a)} chars)" for a in argv)
