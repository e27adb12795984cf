"""onnxruntime sessions: execution-provider preference, logged fallback, FP16 inputs, warm-up.

Providers are tried in the order the config lists them (typically TensorRT,
CUDA, CPU). One this onnxruntime build lacks is skipped with a log line that
says so; CPU is always appended last so a robot without a GPU still runs.
After the session is built, the providers it actually uses are logged, and a
requested GPU provider that onnxruntime dropped (missing CUDA/cuDNN/TensorRT
libraries, an unsupported graph) is logged as a warning naming the fallback.

TensorRT engines take minutes to build; with ``trt_cache_dir`` set they are
cached on disk (``trt_engine_cache_enable``) and reused across processes.

:class:`OnnxModel` wraps a session with its signature: inputs are cast to the
dtypes the model declares (an FP16 export gets float16 tensors, an int32 text
encoder int32 ids), and float16 outputs come back as float32.
"""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import BackendError, ModelMissingError
from ..hints import Hint

__all__ = [
    "GRAPH_OPTIMIZATION_LEVELS",
    "OnnxModel",
    "RuntimeParams",
    "TensorInfo",
    "check_threads",
    "choose_providers",
    "create_session",
    "load_onnx_model",
]

log = logging.getLogger(__name__)

CPU = "CPUExecutionProvider"
CUDA = "CUDAExecutionProvider"
TENSORRT = "TensorrtExecutionProvider"
GRAPH_OPTIMIZATION_LEVELS = ("disable", "basic", "extended", "all")
# onnxruntime's type strings → numpy dtypes
_DTYPES: dict[str, Any] = {
    "tensor(float)": np.float32,
    "tensor(float16)": np.float16,
    "tensor(double)": np.float64,
    "tensor(int64)": np.int64,
    "tensor(int32)": np.int32,
    "tensor(uint8)": np.uint8,
    "tensor(int8)": np.int8,
    "tensor(bool)": np.bool_,
}


@dataclass(frozen=True)
class RuntimeParams:
    """How a backend's ONNX files run: config section ``<role>.<backend>.runtime``."""

    # preference order; unavailable ones are skipped (logged), CPU is always the last resort
    providers: tuple[str, ...] = (CUDA, CPU)
    threads: int = 0  # intra-op threads on CPU; 0: onnxruntime decides
    graph_optimization: str = "all"  # one of GRAPH_OPTIMIZATION_LEVELS
    warmup_runs: int = 1  # inference runs on load, so the first frame is not the slow one
    cuda_device: int = 0
    trt_cache_dir: str = ""  # TensorRT engine + timing cache folder ("" = no engine cache)
    trt_fp16: bool = False  # let TensorRT build FP16 engines from an FP32 model

    def __post_init__(self) -> None:
        if self.graph_optimization not in GRAPH_OPTIMIZATION_LEVELS:
            raise ValueError(
                f"graph_optimization: expected one of {', '.join(GRAPH_OPTIMIZATION_LEVELS)}, "
                f"got {self.graph_optimization!r}"
            )
        check_threads(self.threads)
        if not 0 <= self.warmup_runs <= 100:
            raise ValueError(f"warmup_runs: expected 0 to 100, got {self.warmup_runs}")


MAX_THREADS = 256  # more intra-op threads than this is a typo, and onnxruntime hangs on 100000


def check_threads(threads: int) -> None:
    """ValueError unless ``threads`` is 0 (onnxruntime decides) to MAX_THREADS."""
    if not 0 <= threads <= MAX_THREADS:
        raise ValueError(f"threads: expected 0 (automatic) to {MAX_THREADS}, got {threads}")


def choose_providers(
    requested: Sequence[str], available: Sequence[str]
) -> tuple[list[str], list[str]]:
    """(providers to ask onnxruntime for, in order; a reason for each one skipped)."""
    chosen = [p for p in dict.fromkeys(requested) if p in available]
    reasons = [
        f"{p} is not available in this onnxruntime build (it has: {', '.join(available)})"
        for p in dict.fromkeys(requested)
        if p not in available
    ]
    if CPU not in chosen:
        chosen.append(CPU)
    return chosen, reasons


def _provider_options(name: str, runtime: RuntimeParams) -> dict[str, Any]:
    if name == TENSORRT:
        options: dict[str, Any] = {"device_id": runtime.cuda_device}
        if runtime.trt_cache_dir:
            cache = Path(runtime.trt_cache_dir).expanduser()
            cache.mkdir(parents=True, exist_ok=True)
            options.update(
                trt_engine_cache_enable=True,
                trt_engine_cache_path=str(cache),
                trt_timing_cache_enable=True,
                trt_timing_cache_path=str(cache),
            )
        if runtime.trt_fp16:
            options["trt_fp16_enable"] = True
        return options
    if name == CUDA:
        return {"device_id": runtime.cuda_device}
    return {}


# One CPU arena for every session of the process: the models run one at a time (the
# serving queue), so the detectors' activations reuse the segmenter's memory instead of
# each session keeping its own (the default chain's sessions held 304 MB after a run,
# 263 MB sharing one). The first chunk must be set: onnxruntime's doubling from a zero
# initial chunk never ends.
SHARED_ARENA_FIRST_CHUNK = 128 << 20


@functools.cache
def _shared_cpu_arena(ort: Any) -> bool:
    """Register the process-wide CPU arena once; False if this onnxruntime cannot."""
    try:
        memory = ort.OrtMemoryInfo(
            "Cpu", ort.OrtAllocatorType.ORT_ARENA_ALLOCATOR, 0, ort.OrtMemType.DEFAULT
        )
        arena = ort.OrtArenaCfg(
            {"arena_extend_strategy": 0, "initial_chunk_size_bytes": SHARED_ARENA_FIRST_CHUNK}
        )
        ort.create_and_register_allocator(memory, arena)
    except Exception as exc:  # older builds lack the API; sessions keep their own arenas
        log.info("onnxruntime: no shared CPU arena (%s); each session keeps its own", exc)
        return False
    return True


def create_session(
    path: Path,
    providers: Sequence[str],
    threads: int = 0,
    *,
    runtime: RuntimeParams | None = None,
) -> Any:
    """An InferenceSession over the first available of ``providers`` (preference order).

    ``threads`` = 0 lets onnxruntime choose. ``runtime`` adds the graph
    optimisation level, the CUDA device and the TensorRT engine cache; its own
    ``providers``/``threads`` are ignored in favour of the positional ones.
    """
    import onnxruntime as ort  # heavy: imported on load, never at plugin import

    runtime = runtime or RuntimeParams()
    chosen, reasons = choose_providers(providers, ort.get_available_providers())
    for reason in reasons:
        log.info("%s: %s", path.name, reason)
    options = ort.SessionOptions()
    options.log_severity_level = 3  # warnings from graph optimisers are noise to users
    if threads > 0:
        options.intra_op_num_threads = threads
    # Worker threads that spin after a run steal the cores from the next session's run:
    # with two detectors in turn (the fusion) both ran 2x slower (fused 78 → 41 ms here)
    options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    # The memory pattern pre-plans one block per run that the CPU arena then keeps: U^2-Net-p
    # held ~465 MB that way; without it ~250 MB, at the same CPU time per run (831 vs 839 ms,
    # interleaved medians on a loaded 2-core machine), the detectors the same
    options.enable_mem_pattern = False
    if _shared_cpu_arena(ort):
        options.add_session_config_entry("session.use_env_allocators", "1")
    levels = ort.GraphOptimizationLevel
    options.graph_optimization_level = {
        "disable": levels.ORT_DISABLE_ALL, "basic": levels.ORT_ENABLE_BASIC,
        "extended": levels.ORT_ENABLE_EXTENDED, "all": levels.ORT_ENABLE_ALL,
    }[runtime.graph_optimization]  # fmt: skip
    with_options = [(p, _provider_options(p, runtime)) for p in chosen]
    try:
        session = ort.InferenceSession(str(path), sess_options=options, providers=with_options)
    except Exception as exc:  # onnxruntime raises its own unrelated exception types
        raise BackendError(
            f"onnxruntime cannot load {path}: {exc}",
            hints=[
                Hint.fix_setup(
                    f"vlaskills models check {path} --role ROLE",
                    "check the model file",
                ),
            ],
        ) from exc
    used = session.get_providers()
    for dropped in (p for p in chosen if p not in used):
        log.warning("%s: %s was requested and is installed but onnxruntime could not use it "
                    "(missing GPU libraries or unsupported nodes); running on %s",
                    path.name, dropped, ", ".join(used))  # fmt: skip
    log.info("%s: running on %s", path.name, ", ".join(used))
    return session


@dataclass(frozen=True)
class TensorInfo:
    """One declared input or output: name, onnxruntime type string, shape (int, str or None)."""

    name: str
    type: str
    shape: tuple[int | str | None, ...]

    @property
    def dtype(self) -> Any:
        return _DTYPES.get(self.type, np.float32)

    def static_dim(self, axis: int) -> int | None:
        """The axis' size when fixed in the file, else None (dynamic)."""
        dim = self.shape[axis] if -len(self.shape) <= axis < len(self.shape) else None
        return dim if isinstance(dim, int) and dim > 0 else None


class OnnxModel:
    """A loaded ONNX file: its session, signature, metadata and the providers in use."""

    def __init__(self, session: Any, path: Path) -> None:
        self.session = session
        self.path = path
        self.inputs = {
            i.name: TensorInfo(i.name, i.type, tuple(i.shape)) for i in session.get_inputs()
        }
        self.outputs = {
            o.name: TensorInfo(o.name, o.type, tuple(o.shape)) for o in session.get_outputs()
        }
        self.metadata: dict[str, str] = dict(session.get_modelmeta().custom_metadata_map)

    @property
    def providers(self) -> list[str]:
        providers: list[str] = self.session.get_providers()
        return providers

    def run(
        self, feeds: Mapping[str, np.ndarray], outputs: Sequence[str] | None = None
    ) -> dict[str, np.ndarray]:
        """Cast ``feeds`` to the declared dtypes, run; outputs by name (float16 → float32)."""
        cast = {}
        for name, value in feeds.items():
            info = self.inputs.get(name)
            if info is None:
                raise BackendError(
                    f"{self.path.name} has no input '{name}'; it has: {', '.join(self.inputs)}"
                )
            cast[name] = np.ascontiguousarray(value, dtype=info.dtype)
        names = list(outputs) if outputs is not None else list(self.outputs)
        try:
            values = self.session.run(names, cast)
        except Exception as exc:  # onnxruntime's own exception types
            raise BackendError(f"{self.path.name} failed to run: {exc}") from exc
        return {
            n: v.astype(np.float32) if v.dtype == np.float16 else v
            for n, v in zip(names, values, strict=True)
        }

    def warm_up(self, feeds: Mapping[str, np.ndarray], runs: int) -> float:
        """Run ``runs`` times (CUDA kernels, TensorRT engines, arenas); returns the last ms."""
        elapsed = 0.0
        for _ in range(runs):
            start = time.perf_counter()
            self.run(feeds)
            elapsed = (time.perf_counter() - start) * 1000
        if runs:
            log.info("%s: warm-up run %.1f ms on %s", self.path.name, elapsed, self.providers[0])
        return elapsed


def load_onnx_model(path: str | Path, runtime: RuntimeParams, *, key: str) -> OnnxModel:
    """Open ``path`` with ``runtime``; ``key`` is the config key naming the file (for errors)."""
    file = Path(path).expanduser() if path else None
    if file is None or not file.is_file():
        raise ModelMissingError(
            f"{key}: " + (f"file {file} does not exist" if file else "no ONNX file is set"),
            hints=[
                Hint.fix_setup(
                    "vlaskills models check",
                    f"export the model to ONNX and set {key}=/path/to/model.onnx "
                    "(see docs/gpu.md); check it with `vlaskills models check`",
                )
            ],
        )
    session = create_session(file, runtime.providers, runtime.threads, runtime=runtime)
    return OnnxModel(session, file)
