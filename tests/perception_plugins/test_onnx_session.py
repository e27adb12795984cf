"""Execution providers: preference order, logged fallback, options, dtype casting, warm-up."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from tests.perception_plugins.onnx_graphs import clip_text_graph, yolo_graph
from vlaskills.failures import BackendError
from vlaskills.perception_plugins.onnx_session import (
    CPU,
    CUDA,
    TENSORRT,
    RuntimeParams,
    _provider_options,
    choose_providers,
    create_session,
    load_onnx_model,
)


@pytest.mark.parametrize(
    ("requested", "available", "chosen", "skipped"),
    [
        ((TENSORRT, CUDA, CPU), (TENSORRT, CUDA, CPU), [TENSORRT, CUDA, CPU], 0),
        ((TENSORRT, CUDA, CPU), (CUDA, CPU), [CUDA, CPU], 1),
        ((TENSORRT, CUDA), (CPU,), [CPU], 2),  # CPU is always the last resort
        ((CUDA, CUDA, CPU), (CUDA, CPU), [CUDA, CPU], 0),
        ((), (CPU,), [CPU], 0),
    ],
)
def test_providers_in_preference_order_with_reasons(requested, available, chosen, skipped):
    got, reasons = choose_providers(requested, available)
    assert got == chosen and len(reasons) == skipped
    assert all("not available in this onnxruntime build" in r for r in reasons)


def test_tensorrt_engines_are_cached_where_configured(tmp_path):
    runtime = RuntimeParams(trt_cache_dir=str(tmp_path / "trt"), trt_fp16=True, cuda_device=1)
    options = _provider_options(TENSORRT, runtime)
    assert options["trt_engine_cache_enable"] and options["trt_fp16_enable"]
    assert options["trt_engine_cache_path"] == str(tmp_path / "trt") and (tmp_path / "trt").is_dir()
    assert options["device_id"] == 1 and _provider_options(CUDA, runtime) == {"device_id": 1}
    assert "trt_engine_cache_enable" not in _provider_options(TENSORRT, RuntimeParams())


def test_the_provider_used_is_logged_and_a_gpu_one_is_used_where_present(tmp_path, caplog):
    import onnxruntime as ort

    path = yolo_graph(tmp_path / "y.onnx", np.zeros((5, 16), np.float32), size=(64, 64))
    with caplog.at_level(logging.INFO, logger="vlaskills.perception_plugins.onnx_session"):
        session = create_session(
            path, (TENSORRT, CUDA, CPU), 1, runtime=RuntimeParams(graph_optimization="basic")
        )
    used = session.get_providers()
    if CUDA in ort.get_available_providers():
        assert used[0] in (TENSORRT, CUDA)
    else:
        assert used == [CPU]
        assert "CUDAExecutionProvider is not available" in caplog.text
    assert f"running on {', '.join(used)}" in caplog.text


def test_inputs_are_cast_to_the_declared_dtype(tmp_path):
    model = load_onnx_model(
        clip_text_graph(tmp_path / "t.onnx", [5, 6, 7], hf=False),
        RuntimeParams(providers=(CPU,)),
        key="k",
    )
    assert model.inputs["input"].dtype == np.int32
    ids = np.zeros((1, 77), np.int64)
    ids[0, :3] = [5, 5, 7]
    out = model.run({"input": ids})["output"]
    np.testing.assert_allclose(out, [[2.001, 0.001, 1.001]], rtol=1e-6)
    with pytest.raises(BackendError, match="no input 'input_ids'"):
        model.run({"input_ids": ids})
    assert model.warm_up({"input": ids}, 2) > 0.0 and model.warm_up({"input": ids}, 0) == 0.0


def test_runtime_params_are_validated_and_bad_files_fail_as_backend_errors(tmp_path):
    with pytest.raises(ValueError, match="graph_optimization"):
        RuntimeParams(graph_optimization="max")
    (tmp_path / "bad.onnx").write_bytes(b"garbage")
    with pytest.raises(BackendError, match="cannot load") as info:
        load_onnx_model(tmp_path / "bad.onnx", RuntimeParams(providers=(CPU,)), key="x.model_path")
    assert info.value.hints[0].action == "fix_setup"
    assert info.value.hints[0].args["command"].startswith("vlaskills models check ")


ONNX_PLUGINS = ("yolo_onnx", "grounding_dino_onnx", "sam_onnx", "clip_onnx")


def test_onnx_plugin_modules_import_light_and_register():
    import subprocess
    import sys

    modules = ", ".join(f"vlaskills.perception_plugins.{m}" for m in ONNX_PLUGINS)
    code = (
        f"import sys, {modules}; heavy = {{'onnxruntime', 'cv2', 'onnx', 'PIL', 'tokenizers'}}"
        "; print(sorted(heavy & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"

    import importlib

    from vlaskills.backends import Role
    from vlaskills.config import RoleConfig
    from vlaskills.plugins import Registry

    extra = [importlib.import_module(f"vlaskills.perception_plugins.{m}") for m in ONNX_PLUGINS]
    registry = Registry.discover(entry_points=False)
    missing = [
        m for m in extra if not any(n == m.__name__.rsplit(".", 1)[1] for _, n in registry.backends)
    ]
    registry = Registry.discover(entry_points=False, extra=missing)
    roles = {
        "yolo_onnx": Role.DETECTOR,
        "grounding_dino_onnx": Role.DETECTOR,
        "sam_onnx": Role.SEGMENTER,
        "clip_onnx": Role.VERIFIER,
    }
    for name, role in roles.items():
        info = registry.get(role, name)
        assert info.params is not None
        params = registry.params_for(
            role,
            RoleConfig(
                name,
                {
                    name: {
                        "runtime": {
                            "providers": ["TensorrtExecutionProvider", "CPUExecutionProvider"],
                            "threads": 2,
                        }
                    }
                },
            ),
        )
        assert params.runtime.providers[0] == "TensorrtExecutionProvider"


def test_signature_graph_latency_is_labelled(model_store):
    from vlaskills.bench.signature import signature_graph_latency
    from vlaskills.types import Frame

    frame = Frame(rgb=np.full((480, 640, 3), 120, np.uint8))
    report = signature_graph_latency(
        1, frame=frame, models=model_store, runtime=RuntimeParams(providers=(CPU,), warmup_runs=0)
    )
    assert report["label"] == "signature graph" and set(report["backends"]) == set(ONNX_PLUGINS)
    for stages in report["backends"].values():
        assert stages.pop("providers") == [CPU]
        assert all(row["median_ms"] >= 0 and row["runs"] >= 1 for row in stages.values())


def test_the_gpu_config_validates_against_the_onnx_backends():
    import importlib

    from vlaskills.config import default_config_path, load_config
    from vlaskills.plugins import Registry

    config = load_config(default_config_path().parent / "gpu.yaml")
    registry = Registry.discover(entry_points=False)
    if ("detector", "grounding_dino_onnx") not in {(r.value, n) for r, n in registry.backends}:
        plugins = [
            importlib.import_module(f"vlaskills.perception_plugins.{m}") for m in ONNX_PLUGINS
        ]
        registry = Registry.discover(entry_points=False, extra=plugins)
    chosen = {role: config.role(role).backend for role in ("detector", "segmenter", "verifier")}
    assert chosen == {
        "detector": "grounding_dino_onnx",
        "segmenter": "sam_onnx",
        "verifier": "clip_onnx",
    }
    sam = registry.params_for("segmenter", config.segmenter)
    assert sam.runtime.providers[0] == "TensorrtExecutionProvider" and sam.runtime.trt_cache_dir
    assert registry.params_for("detector", config.detector).runtime.providers[0] == CUDA
