"""Writing frames and datasets in the format :mod:`.dataset` reads (docs/eval.md)."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .cases import Category, EvalFrame
from .coco import encode_rle, xyxy_to_xywh

__all__ = ["FORMAT_VERSION", "write_dataset", "write_frame", "write_manifest"]

FORMAT_VERSION = 1


def _round(values: Sequence[float], digits: int = 6) -> list[float]:
    return [round(float(v), digits) for v in values]


def write_frame(case: EvalFrame, folder: str | Path) -> Path:
    """Write ``case`` as a frame folder (depth: PNG in mm when it is whole mm, else .npy)."""
    import cv2

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    frame = case.frame
    cv2.imwrite(str(folder / "rgb.png"), frame.rgb[:, :, ::-1])
    if frame.depth is not None:
        depth = np.nan_to_num(frame.depth, nan=0.0, posinf=0.0, neginf=0.0)
        millimetres = np.round(depth * 1000.0)
        if np.allclose(millimetres, depth * 1000.0, atol=1e-3) and millimetres.max() < 65536:
            cv2.imwrite(str(folder / "depth.png"), millimetres.astype(np.uint16))
        else:
            np.save(folder / "depth.npy", frame.depth.astype(np.float32))
    if frame.intrinsics is not None:
        k = frame.intrinsics
        intrinsics = {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
        intrinsics |= {"width": k.width, "height": k.height}
        (folder / "intrinsics.json").write_text(json.dumps(intrinsics, indent=1))
    categories = list(case.categories) + [
        Category(o.label) for o in case.objects if o.label not in {c.name for c in case.categories}
    ]
    category_ids = {
        c.name: i + 1 for i, c in enumerate(dict((c.name, c) for c in categories).values())
    }
    annotations = []
    for o in case.objects:
        row: dict[str, Any] = {
            "id": o.id,
            "image_id": 1,
            "category_id": category_ids[o.label],
            "bbox": _round(xyxy_to_xywh(o.bbox), 2),
            "area": int(np.count_nonzero(o.mask)) if o.mask is not None else 0,
            "iscrowd": 0,
        }
        if o.mask is not None:
            row["segmentation"] = encode_rle(o.mask)
        attributes = {
            k: v for k, v in (("colour", o.colour), ("occlusion", o.occlusion)) if v is not None
        }
        if attributes:
            row["attributes"] = attributes
        if o.pose is not None:
            p = o.pose
            row["pose"] = {
                "shape": p.shape,
                "position": _round(p.position),
                "orientation": _round(p.orientation, 8),
                "dimensions": _round(p.dimensions),
            }
            if p.visible_centroid is not None:
                row["pose"]["visible_centroid"] = _round(p.visible_centroid)
        annotations.append(row)
    coco = {
        "info": {"description": f"vlaskills eval frame {case.name}", "version": FORMAT_VERSION},
        "images": [{"id": 1, "file_name": "rgb.png", "width": frame.width, "height": frame.height}],
        "categories": [
            {"id": category_ids[c.name], "name": c.name}
            for c in dict((c.name, c) for c in categories).values()
        ],
        "annotations": annotations,
    }
    (folder / "annotations.json").write_text(json.dumps(coco))
    queries = [
        {
            "query": q.query,
            "skill": q.skill,
            "kind": q.kind,
            **({"target": list(q.targets)} if q.targets else {"failure": list(q.failures)}),
        }
        for q in case.queries
    ]
    (folder / "queries.json").write_text(json.dumps({"queries": queries}, indent=1))
    meta = {
        "name": case.name,
        "frame_id": frame.frame_id,
        "feed": sorted(case.feed),
        "measure_detection": case.measure_detection,
        "set": list(case.overrides),
        "tags": dict(case.tags),
    }
    (folder / "frame.json").write_text(json.dumps(meta, indent=1))
    return folder


def write_manifest(
    folder: str | Path,
    name: str,
    frame_names: Sequence[str],
    thresholds: Mapping[str, Mapping[str, float]] | None = None,
) -> Path:
    """dataset.json listing ``frame_names`` (folders under ``folder``)."""
    path = Path(folder) / "dataset.json"
    manifest: dict[str, Any] = {
        "name": name,
        "version": FORMAT_VERSION,
        "frames": list(frame_names),
    }
    if thresholds:
        manifest["thresholds"] = {k: dict(v) for k, v in thresholds.items()}
    path.write_text(json.dumps(manifest, indent=1))
    return path


def write_dataset(frames: Iterable[EvalFrame], folder: str | Path, name: str) -> int:
    """Write every frame under ``folder`` plus a dataset.json listing them; returns the count."""
    names = [write_frame(case, Path(folder) / case.name).name for case in frames]
    write_manifest(folder, name, names)
    return len(names)
