"""``vlaskills bench`` building blocks: the Middlebury frame, staged timing, the report.

Structure only: a benchmark's numbers are reported by ``vlaskills bench``, never asserted.
"""

from __future__ import annotations

import numpy as np
import pytest

from vlaskills.bench import format_middlebury, middlebury_bench
from vlaskills.bench.cli import bench_envelope
from vlaskills.bench.measure import measure_staged, members_of
from vlaskills.samples import MIDDLEBURY_CALIBRATION, middlebury_frame, sample_frame
from vlaskills.timing import RunContext


def test_native_middlebury_frame_and_the_640x480_sample():
    native = middlebury_frame()
    f, cx, cy, doffs, baseline_mm = MIDDLEBURY_CALIBRATION
    assert native.rgb.shape == (500, 741, 3) and native.depth.shape == (500, 741)
    k = native.intrinsics
    assert (k.fx, k.fy, k.cx, k.cy, k.width, k.height) == (f, f, cx, cy, 741, 500)
    from skimage import data

    disparity = data.stereo_motorcycle()[2]
    known = np.isfinite(disparity)
    assert np.all(native.depth[~known] == 0)
    expected = f * baseline_mm / (disparity[known] + doffs) / 1000
    assert np.allclose(native.depth[known], expected, rtol=1e-6)

    small, source = sample_frame()
    assert "Middlebury" in source
    assert small.rgb.shape == (480, 640, 3) and small.depth.shape == (480, 640)
    assert small.intrinsics.fx == pytest.approx(f * 640 / 741)
    assert small.intrinsics.fy == pytest.approx(f * 480 / 500)


def test_measure_staged_collects_every_stage_of_every_run():
    calls = []

    def run(timings: RunContext) -> int:
        calls.append(1)
        with timings.stage("model"):
            pass
        if len(calls) % 2:
            with timings.stage("zoom"):
                pass
        return len(calls)

    summary, stages, samples, last = measure_staged(run, repeat=4, warmup=1)
    assert summary["runs"] == 4 and len(samples) == 4 and last == 5
    assert set(stages) == {"model", "zoom"} and len(stages["zoom"]) == 4
    assert stages["zoom"][0] == 0.0 or stages["zoom"][1] == 0.0  # absent from a run: 0


def test_members_of_a_fusion_and_of_a_staged_detector():
    class Staged:
        def forward(self, tensor):
            return tensor

    class Fused:
        members = (("a", Staged()), ("b", object()))

    assert [n for n, _ in members_of(Fused(), "fusion")] == ["a"]
    staged = Staged()
    assert members_of(staged, "nanodet") == [("nanodet", staged)]
    assert members_of(object(), "open_vocab") == []


@pytest.mark.model
@pytest.mark.slow
def test_middlebury_bench_report(perception):
    report = middlebury_bench(perception, repeat=1, detectors=("mobilenet_ssd",))
    assert report["native_size"] == [741, 500] and report["detector_size"] == [640, 480]
    alone = report["detectors"]["mobilenet_ssd"]
    assert {"preprocess", "model", "decode", "detect"} <= set(alone)
    configured = report["configured_detect"]
    assert configured["backend"] == "fusion"
    assert {"model", "model.nanodet", "model.mobilenet_ssd"} <= set(configured["stages"])
    find = report["find"]
    assert find["members"] == ["nanodet", "mobilenet_ssd"]
    for key in ("rgb", "rgbd"):
        assert find[key]["outcome"] == "found"
        assert find[key]["target"]["label"] == "motorcycle"
        assert find[key]["find_vs_model"] > 0 and find[key]["find_vs_model_in_run"] > 0
    assert "pose" in find["rgbd"]["stages"] and "pose" not in find["rgb"]["stages"]
    miss = report["zoom_miss"]
    assert miss["zoom"] is not None and miss["zoom"]["median_ms"] > 0  # the second look ran
    text = "\n".join(format_middlebury(report))
    assert "find / model" in text and "zoom pass" in text and "mobilenet_ssd model" in text


def test_bench_json_is_the_projects_envelope():
    report = {"stages": {"detect": {"median_ms": 1.0, "p95_ms": 1.2, "runs": 2}}, "pose_ms": 0.4}
    answer = bench_envelope(report)
    assert (answer["ok"], answer["skill"], answer["result"]) == (True, "bench", report)
    assert "failure" not in answer


def test_camera_frames_are_new_frames_of_the_same_scene():
    from vlaskills.bench.chain import camera_frames

    native = middlebury_frame()
    frames = camera_frames(native, start=7)
    a, b = next(frames), next(frames)
    assert a is not b and a.rgb is not native.rgb and a.depth is not native.depth
    assert a.rgb[0, 0, 0] == 7 and b.rgb[0, 0, 0] == 8  # the content differs run to run
    assert np.array_equal(a.rgb[1:], native.rgb[1:]) and np.array_equal(a.depth, native.depth)
    assert a.intrinsics == native.intrinsics and (a.width, a.height) == (741, 500)


def test_the_chain_sections_read_the_eval_queries_and_count_top_level_stages():
    from vlaskills.bench.chain import eval_queries, skill_ms

    queries = eval_queries()
    assert len(queries) >= 20 and "the motorcycle" in queries and len(set(queries)) == len(queries)
    assert skill_ms({"model": 10.0, "model.nanodet": 7.0, "segment": 5.0}) == 15.0


@pytest.mark.model
@pytest.mark.slow
def test_middlebury_default_find_and_chain_sections(perception):
    from vlaskills.bench.chain import chain_bench, format_chain, middlebury_find_bench

    found = middlebury_find_bench(perception, repeat=2, queries=("the motorcycle", "the helmet"))
    assert found["find"]["runs"] == 2 and found["queries"] == 2
    assert sum(found["outcomes"].values()) == 2 and found["outcomes"].get("ok") == 1
    assert found["segmenter"] == perception.config.segmenter.backend
    assert {"model", "segment", "pose"} <= set(found["stages"])  # the learned mask and pose ran
    chain = chain_bench(perception, repeat=1)
    assert list(chain["steps"]) == [
        "find_object",
        "verify_object",
        "localize_pose",
        "propose_grasp",
    ]
    assert chain["outcomes"]["find_object"] == "ok" and chain["ratio"] > 0
    assert chain["chain"]["median_ms"] >= chain["steps"]["find_object"]["median_ms"]
    text = "\n".join(format_chain({"middlebury_default_find": found, "chain": chain}))
    assert "chain / find" in text and "default find" in text


@pytest.mark.model
@pytest.mark.slow
def test_faces_and_concurrency_sections():
    from vlaskills.bench.concurrency import concurrency_bench, format_concurrency
    from vlaskills.bench.faces import faces_bench, format_faces

    faces = faces_bench(repeat=1)
    for face in ("mcp", *(("ros",) if "ros" in faces else ())):
        row = faces[face]
        assert row["outcome"] == "ok" and row["round_trip"]["runs"] == 1
        assert row["overhead_ms"] is not None and row["target_ms"] == 10.0
    assert "mcp (stdio)" in "\n".join(format_faces(faces))
    busy = concurrency_bench(calls=1)
    assert busy["clients"] == 4 and busy["latency"]["runs"] == 4
    assert busy["outcomes"] == {"ok": 4} and busy["refused"] == 0
    assert sorted(busy["per_client"]) == [f"client{i}" for i in range(4)]
    assert all(c["calls"] == 1 and c["max_wait_ms"] >= 0 for c in busy["per_client"].values())
    assert "per-client max wait" in "\n".join(format_concurrency(busy))
