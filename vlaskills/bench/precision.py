"""INT8 against FP32 (and smaller inputs) for the u2netp segmenter: speed and mask IoU.

    .venv/bin/python -m vlaskills.bench.precision [--repeat 20] [--scenes 2] [--out FILE]

Every variant segments every labelled box of the committed real frames
(eval/real: coffee, astronaut, chelsea, Middlebury) one box at a time; the
variants take turns box by box, so a busy machine slows them alike (the medians
compare; their absolute values depend on the load, which the report states).
Quality: IoU of each box's mask with the FP32 320 mask of the same box, and
with the exact mask of each object in generated scenes (vlaskills.eval.scenes).
``--montage OUT.png`` draws every labelled box's mask per variant, to look at:
the FP32 320 mask is itself partial or empty on some of them (docs/speed.md).
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..models import ModelStore
from ..perception_plugins.u2netp import U2NetPParams, U2NetPSegmenter
from ..types import Frame

__all__ = ["VARIANTS", "mask_iou", "mask_montage", "precision_bench"]

# name → u2netp params; the first is the reference the others are compared with
_AT_320 = {"input_size": 320, "min_input": 320}  # the model's own size
VARIANTS: dict[str, dict[str, Any]] = {
    "fp32 320": _AT_320,
    "int8 320": {**_AT_320, "precision": "int8"},
    "fp32 min 160": {**_AT_320, "min_input": 160},
    "fp32 224 (default)": {},
}


@dataclass(frozen=True)
class _Box:
    frame: Frame
    xyxy: np.ndarray  # (1, 4) float32
    truth: np.ndarray | None  # (H, W) bool exact mask, generated scenes only


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two (H, W) bool masks; 1.0 when both are empty."""
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else float(np.count_nonzero(a & b) / union)


def _boxes(real: Path, scenes: int) -> tuple[list[_Box], list[_Box]]:
    from ..eval.dataset import load_frame_dir
    from ..eval.scenes import SceneSpec, generate_scene

    labelled = []
    for folder in sorted(p for p in real.iterdir() if (p / "annotations.json").is_file()):
        item = load_frame_dir(folder)
        for obj in item.objects:
            labelled.append(_Box(item.frame, np.array([obj.bbox], np.float32), None))
    exact = []
    for seed in range(scenes):
        (item,) = generate_scene(SceneSpec(seed=seed, noise=("none",)))
        for obj in item.objects:
            if obj.mask is not None and obj.mask.any():
                exact.append(_Box(item.frame, np.array([obj.bbox], np.float32), obj.mask))
    return labelled, exact


def precision_bench(
    store: ModelStore, real: Path, repeat: int = 20, scenes: int = 2
) -> dict[str, dict[str, float]]:
    """Per variant: median ms per box, median and minimum IoU vs the FP32 320 mask on
    the labelled real boxes, median IoU vs the exact mask of generated objects."""
    segmenters = {n: U2NetPSegmenter(U2NetPParams(**p), store) for n, p in VARIANTS.items()}
    for segmenter in segmenters.values():
        segmenter.load()
    labelled, exact = _boxes(real, scenes)
    times: dict[str, list[float]] = {n: [] for n in segmenters}
    masks: dict[str, list[np.ndarray]] = {n: [] for n in segmenters}
    for rep in range(max(1, repeat // max(1, len(labelled)) + 1)):
        for box in labelled:
            for name, segmenter in segmenters.items():
                start = time.perf_counter()
                mask = segmenter.segment(box.frame, box.xyxy)[0]
                times[name].append(time.perf_counter() - start)
                if rep == 0:
                    masks[name].append(mask)
    reference = masks[next(iter(segmenters))]
    report = {}
    for name, segmenter in segmenters.items():
        vs_fp32 = [mask_iou(m, r) for m, r in zip(masks[name], reference, strict=True)]
        vs_truth = [
            mask_iou(segmenter.segment(b.frame, b.xyxy)[0], b.truth)
            for b in exact
            if b.truth is not None
        ]
        report[name] = {
            "ms_per_box": 1e3 * float(np.median(times[name])),
            "iou_vs_fp32_median": float(np.median(vs_fp32)),
            "iou_vs_fp32_min": float(np.min(vs_fp32)),
            "iou_vs_truth_median": float(np.median(vs_truth)) if vs_truth else float("nan"),
            "boxes": len(vs_fp32),
            "runs": len(times[name]),
        }
    return report


def mask_montage(store: ModelStore, real: Path, tile: int = 120, columns: int = 4) -> np.ndarray:
    """RGB grid: per labelled real box, its crop with each variant's mask tinted green
    (variants left to right, named on each tile with the box's label)."""
    import cv2

    from ..eval.dataset import load_frame_dir

    segmenters = {n: U2NetPSegmenter(U2NetPParams(**p), store) for n, p in VARIANTS.items()}
    rows = []
    for folder in sorted(p for p in real.iterdir() if (p / "annotations.json").is_file()):
        item = load_frame_dir(folder)
        for obj in item.objects:
            x1, y1, x2, y2 = (int(round(v)) for v in obj.bbox)
            row = []
            for name, segmenter in segmenters.items():
                mask = segmenter.segment(item.frame, np.array([obj.bbox], np.float32))[0]
                crop = item.frame.rgb[y1:y2, x1:x2].copy()
                inside = mask[y1:y2, x1:x2]
                crop[inside] = (crop[inside] * 0.5 + (0, 127, 0)).astype(np.uint8)
                crop = cv2.resize(crop, (tile, tile), interpolation=cv2.INTER_AREA)
                cv2.putText(crop, f"{obj.label[:8]} {name}", (2, 11), 0, 0.33, (255, 255, 0))
                row.append(crop)
            rows.append(np.hstack(row))
    while len(rows) % columns:
        rows.append(np.zeros_like(rows[0]))
    lines = [np.hstack(rows[i : i + columns]) for i in range(0, len(rows), columns)]
    return np.vstack(lines)


_SET_320 = ["segmenter.u2netp.input_size=320", "segmenter.u2netp.min_input=320"]
FIND_VARIANTS: dict[str, list[str]] = {
    "u2netp fp32 320": _SET_320,
    "u2netp int8 320": [*_SET_320, "segmenter.u2netp.precision=int8"],
    "default (u2netp fp32 224)": [],
    "u2netp int8 320 + ssd int8": [
        *_SET_320,
        "segmenter.u2netp.precision=int8",
        "detector.mobilenet_ssd.precision=int8",
    ],
}


def find_bench(store: ModelStore, repeat: int = 20) -> dict[str, float]:
    """Median ms of the default find_object (detect, mask, pose) on the native 741x500
    Middlebury RGB-D frame, per configuration, the configurations taking turns; the
    frame cache is off, so each run detects and segments."""
    from ..config import load_config
    from ..runtime import Perception
    from ..samples import middlebury_frame
    from ..skills.find_object import find_object

    frame = middlebury_frame()
    nocache = ["frame_cache.size=0"]  # every run computes: no result reused across runs
    runs = {
        n: Perception(load_config(overrides=nocache + o), models=store)
        for n, o in FIND_VARIANTS.items()
    }
    times: dict[str, list[float]] = {n: [] for n in runs}
    for perception in runs.values():
        find_object(perception, frame, "motorcycle")  # load and warm up
    for _ in range(repeat):
        for name, perception in runs.items():
            start = time.perf_counter()
            find_object(perception, frame, "motorcycle")
            times[name].append(time.perf_counter() - start)
    return {n: 1e3 * float(np.median(t)) for n, t in times.items()}


def format_table(report: dict[str, dict[str, float]]) -> str:
    lines = [
        f"load average at the end: {' '.join(f'{v:.1f}' for v in os.getloadavg())} "
        f"on {os.cpu_count()} cores",
        "",
        "| u2netp variant | ms per box (median) | IoU vs FP32 320 (median / min) "
        "| IoU vs exact mask (median) | boxes, runs |",
        "|---|---|---|---|---|",
    ]
    for name, row in report.items():
        lines.append(
            f"| {name} | {row['ms_per_box']:.0f} | {row['iou_vs_fp32_median']:.3f} / "
            f"{row['iou_vs_fp32_min']:.2f} | {row['iou_vs_truth_median']:.3f} | "
            f"{row['boxes']}, {row['runs']} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=20, help="runs per variant, at least")
    parser.add_argument("--scenes", type=int, default=2, help="generated scenes (exact masks)")
    parser.add_argument("--frames", default="eval/real", help="labelled real frame folders")
    parser.add_argument("--out", help="also write the table to this file")
    parser.add_argument("--find", action="store_true", help="also time the Middlebury find")
    parser.add_argument("--montage", help="also draw every labelled box's masks to this PNG")
    args = parser.parse_args(argv)
    store = ModelStore()
    if args.montage:
        import cv2

        cv2.imwrite(args.montage, mask_montage(store, Path(args.frames))[:, :, ::-1])
    table = format_table(precision_bench(store, Path(args.frames), args.repeat, args.scenes))
    if args.find:
        rows = [f"| {n} | {ms:.0f} |" for n, ms in find_bench(store, args.repeat).items()]
        table += "\n\n| Middlebury find + mask + pose | ms (median) |\n|---|---|\n"
        table += "\n".join(rows)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")


if __name__ == "__main__":
    main()
