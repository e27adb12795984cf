"""``vlaskills models check FILE --role ROLE``: does an ONNX file fit a backend?

Reads the file's declared inputs and outputs (names, element types, rank,
fixed and dynamic axes) with ``onnx`` and compares them with the signatures
in :mod:`vlaskills.perception_plugins.onnx_signatures`. ``ROLE`` is a
signature key (``sam_onnx.decoder``), a backend name (``sam_onnx``: each of
its files' signatures is tried) or a role (``detector``: every detector's).
The report names the closest signature and every difference from it, e.g.::

    input 'point_coords' axis 1: expected a dynamic axis ('num_points': ...), found fixed size 5

Several signatures can match a file exactly (a loose one, YOLO's "one NCHW
input, a rank-3 output", fits MediaPipe's SSD too): the closest is then the most
specific — fewest outputs the backend would not read, then most fixed sizes and
names — and a file that another backend's signature fits better does not pass
as the requested one (the SSD file is not "a YOLO export").

Loading weights is not needed: the check is as fast as parsing the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .failures import ConfigError, InputError
from .perception_plugins.onnx_session import TensorInfo
from .perception_plugins.onnx_signatures import SIGNATURES, Difference, Signature, compare

__all__ = ["CheckReport", "check_model", "format_report", "read_signature", "targets"]

# onnx TensorProto element types → onnxruntime's type strings (as TensorInfo stores them)
_ELEM_TYPES = {
    1: "tensor(float)",
    10: "tensor(float16)",
    11: "tensor(double)",
    7: "tensor(int64)",
    6: "tensor(int32)",
    9: "tensor(bool)",
    2: "tensor(uint8)",
    3: "tensor(int8)",
}


@dataclass(frozen=True)
class CheckReport:
    """The outcome for one file: the closest signature and what differs from it."""

    path: str
    target: str
    signature: str
    ok: bool
    differences: tuple[Difference, ...]
    inputs: tuple[TensorInfo, ...]
    outputs: tuple[TensorInfo, ...]
    tried: dict[str, int]  # every signature tried → its number of differences
    export_hint: str

    def to_json(self) -> dict[str, Any]:
        def tensor(t: TensorInfo) -> dict[str, Any]:
            return {"name": t.name, "dtype": _dtype(t), "shape": list(t.shape)}

        return {
            "path": self.path,
            "target": self.target,
            "signature": self.signature,
            "ok": self.ok,
            "differences": [
                {"where": d.where, "expected": d.expected, "found": d.found}
                for d in self.differences
            ],
            "inputs": [tensor(t) for t in self.inputs],
            "outputs": [tensor(t) for t in self.outputs],
            "tried": dict(self.tried),
            "export_hint": self.export_hint,
        }


def _dtype(t: TensorInfo) -> str:
    from .perception_plugins.onnx_signatures import dtype_name

    return dtype_name(t)


def read_signature(path: str | Path) -> tuple[list[TensorInfo], list[TensorInfo]]:
    """The declared (inputs, outputs) of an ONNX file; initialisers are not inputs."""
    import onnx

    file = Path(path)
    if not file.is_file():
        raise InputError(f"ONNX file {file} does not exist")
    try:
        model = onnx.load(str(file), load_external_data=False)
    except Exception as exc:  # protobuf raises its own DecodeError
        raise InputError(f"{file} is not an ONNX model: {exc}") from exc
    weights = {init.name for init in model.graph.initializer}

    def info(value: Any) -> TensorInfo:
        kind = value.type.tensor_type
        dims: list[int | str | None] = []
        for dim in kind.shape.dim:
            if dim.HasField("dim_value"):
                dims.append(int(dim.dim_value))
            else:
                dims.append(dim.dim_param or None)
        return TensorInfo(
            value.name, _ELEM_TYPES.get(kind.elem_type, str(kind.elem_type)), tuple(dims)
        )

    inputs = [info(v) for v in model.graph.input if v.name not in weights]
    return inputs, [info(v) for v in model.graph.output]


def targets(role_or_backend: str) -> list[Signature]:
    """The signatures a ``--role`` value selects: a key, a backend name, or a role."""
    if role_or_backend in SIGNATURES:
        return [SIGNATURES[role_or_backend]]
    chosen = [s for s in SIGNATURES.values() if role_or_backend in (s.backend, s.role)]
    if not chosen:
        keys = sorted(
            {
                *SIGNATURES,
                *(s.backend for s in SIGNATURES.values()),
                *(s.role for s in SIGNATURES.values()),
            }
        )
        raise ConfigError(f"--role {role_or_backend!r}: expected one of {', '.join(keys)}")
    return chosen


def specificity(signature: Signature) -> int:
    """How much a signature pins down: its tensors, their names and fixed sizes."""
    specs = (*signature.inputs, *signature.outputs)
    fixed = sum(isinstance(d, int) for spec in specs for d in spec.dims)
    return len(specs) + sum(bool(spec.names) for spec in specs) + fixed


def _rank(signature: Signature, diffs: list[Difference], outputs: list[TensorInfo]) -> tuple:
    unread = max(0, len(outputs) - len(signature.outputs))  # outputs the backend would ignore
    return (len(diffs), unread, -specificity(signature))


def check_model(path: str | Path, role_or_backend: str) -> CheckReport:
    """Compare the file at ``path`` with the signatures ``role_or_backend`` selects."""
    candidates = targets(role_or_backend)
    inputs, outputs = read_signature(path)
    results = [(s, compare(s, inputs, outputs)) for s in candidates]
    best, diffs = min(results, key=lambda r: _rank(r[0], r[1], outputs))
    if not diffs:
        # an exact match of a loose signature: is the file really another backend's?
        rank = _rank(best, diffs, outputs)
        better = [
            s
            for s in SIGNATURES.values()
            if s.backend != best.backend
            and not (found := compare(s, inputs, outputs))
            and _rank(s, found, outputs) < rank
        ]
        if better:
            other = min(better, key=lambda s: _rank(s, [], outputs))
            diffs = [
                Difference(
                    "file",
                    f"{best.key} ({best.description})",
                    f"the exact signature of {other.key} ({other.description}), which "
                    f"fits it better; check it with --role {other.key}",
                )
            ]
    return CheckReport(
        path=str(path),
        target=role_or_backend,
        signature=best.key,
        ok=not diffs,
        differences=tuple(diffs),
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        tried={s.key: len(d) for s, d in results},
        export_hint=best.export_hint,
    )


def _shape(t: TensorInfo) -> str:
    def dim(d: int | str | None) -> str:
        if isinstance(d, int):
            return str(d)
        return d if d and len(d) <= 24 else "dynamic"  # traced shape formulas are unreadable

    return "[" + ", ".join(dim(d) for d in t.shape) + "]"


def format_report(report: CheckReport) -> str:
    """The human-readable report: verdict, the file's tensors, every difference, the fix."""
    verdict = "matches" if report.ok else "does NOT match"
    lines = [
        f"{report.path} {verdict} {report.signature} ({SIGNATURES[report.signature].description})"
    ]
    for kind, tensors in (("input", report.inputs), ("output", report.outputs)):
        for t in tensors:
            lines.append(f"  {kind:<6} {t.name:<20} {_dtype(t):<8} {_shape(t)}")
    for diff in report.differences:
        lines.append(f"  ✗ {diff}")
    if len(report.tried) > 1:
        others = ", ".join(f"{k}: {n}" for k, n in report.tried.items())
        lines.append(f"  differences per signature tried: {others}")
    if not report.ok:
        lines.append(f"  to fix: {report.export_hint}")
    return "\n".join(lines)
