"""The evaluation dataset on disk: frame folders with COCO-style labels, plus generated scenes.

A dataset is a folder (see docs/eval.md for the full format)::

    DATASET/
      dataset.json          optional: name, frame folders, generated scenes, thresholds
      <frame>/              any folder holding annotations.json
        rgb.png             colour image (or rgb.jpg)
        depth.png           optional: 16-bit, times depth_scale (default 0.001: mm)
        depth.npy           ... or float32 metres (0, NaN: no reading)
        intrinsics.json     {"fx", "fy", "cx", "cy", "width", "height"} pixels
        annotations.json    COCO: images, categories, annotations (bbox, segmentation,
                            attributes {colour, occlusion}, optional pose)
        queries.json        {"queries": [{"query", "target" | "failure", "skill", "kind"}]}
        frame.json          optional: rgb/depth sources, depth_scale, frame_id, feed,
                            measure_detection, set (config overrides), tags

``rgb``/``depth`` sources may name a scikit-image sample (``skimage:coffee``,
``skimage:stereo_motorcycle``) so that real-image cases need no image in git.
Generated scenes are described by seeds in dataset.json and rendered on load;
:func:`~.writer.write_frame` writes any frame (generated ones included) in this format.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import InputError
from ..hints import Hint
from ..sources.files import read_depth, read_image
from ..types import CameraIntrinsics, Frame
from .cases import Category, EvalFrame, ObjectTruth, PoseTruth, QueryCase
from .coco import decode_segmentation, xywh_to_xyxy
from .scenes import SceneSpec, frame_name, generate_scene
from .writer import FORMAT_VERSION, write_dataset, write_frame, write_manifest

__all__ = [
    "FORMAT_VERSION",
    "Dataset",
    "load_dataset",
    "load_frame_dir",
    "write_dataset",
    "write_frame",
    "write_manifest",
]

# Middlebury 2014 "motorcycle" at scikit-image's size (its docstring): f, cx, cy, doffs, baseline
MIDDLEBURY = (994.978, 311.193, 254.877, 31.086, 193.001)


@dataclass(frozen=True)
class Dataset:
    """Frame folders and scene specs to evaluate, and the thresholds a run must meet.

    thresholds: metric path (slash-separated keys of the summary) → {"max": x} or
    {"min": y}.
    """

    name: str
    root: Path
    frame_dirs: tuple[Path, ...] = ()
    scenes: tuple[SceneSpec, ...] = ()
    thresholds: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def frames(self, only: str = "") -> Iterator[EvalFrame]:
        """Every frame (whose name contains ``only``), loaded or rendered lazily.

        Generated scenes come first; a scene none of whose frames match is not rendered.
        """
        for spec in self.scenes:
            if only and not any(only in frame_name(spec, n) for n in spec.noise):
                continue
            yield from (f for f in generate_scene(spec) if only in f.name)
        for path in self.frame_dirs:
            case = load_frame_dir(path)
            if only in case.name:
                yield case

    @property
    def frame_count(self) -> int:
        return sum(len(s.noise) for s in self.scenes) + len(self.frame_dirs)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path} does not exist") from None
    except (OSError, ValueError) as exc:
        raise InputError(f"{path} is not readable JSON: {exc}") from exc


# generous bounds on a 'generate' entry: scenes per entry, seeds, queries per scene
MAX_SCENES = 10_000
MAX_SEED = 2**31 - 1
MAX_QUERIES = 1_000


def _count(value: Any, name: str, low: int, high: int) -> int:
    """An integer in [low, high] (not a bool, a float or a string), else ValueError."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"'{name}': expected an integer from {low} to {high}, got {value!r}")
    return value


def _seeds(seeds: Any) -> list[int]:
    if isinstance(seeds, Mapping):
        unknown = sorted(set(seeds) - {"start", "count"})
        if unknown:
            raise ValueError(f"'seeds.{unknown[0]}': unknown key; expected start, count")
        if "count" not in seeds:
            raise ValueError("'seeds': expected {start, count}, 'count' is missing")
        start = _count(seeds.get("start", 0), "seeds.start", 0, MAX_SEED)
        count = _count(seeds["count"], "seeds.count", 1, MAX_SCENES)
        return list(range(start, start + count))
    if not isinstance(seeds, list) or not seeds:
        raise ValueError(f"'seeds': expected a non-empty list or {{start, count}}, got {seeds!r}")
    if len(seeds) > MAX_SCENES:
        raise ValueError(f"'seeds': at most {MAX_SCENES} seeds, got {len(seeds)}")
    return [_count(seed, f"seeds[{i}]", 0, MAX_SEED) for i, seed in enumerate(seeds)]


def _scene_specs(entries: Any, where: Path) -> list[SceneSpec]:
    if not isinstance(entries, list):
        raise InputError(f"{where}: 'generate': expected a list of entries, got {entries!r}")
    specs = []
    for entry in entries:
        try:
            if not isinstance(entry, Mapping):
                raise ValueError(f"expected an object, got {entry!r}")
            seeds = _seeds(entry.get("seeds", [0]))
            queries = _count(entry.get("queries", 12), "queries", 0, MAX_QUERIES)
            clutter = entry.get("clutter", "medium")
            levels = [clutter] if isinstance(clutter, str) else list(clutter)
            if not levels:
                raise ValueError("'clutter': expected a level or a non-empty list of levels")
            for i, seed in enumerate(seeds):
                specs.append(
                    SceneSpec(
                        layout=str(entry.get("layout", "tabletop")),
                        seed=seed,
                        clutter=str(levels[i % len(levels)]),
                        noise=tuple(entry.get("noise", ("none", "low", "realistic", "heavy"))),
                        queries=queries,
                    )
                )
        except (ValueError, TypeError, KeyError) as exc:
            shown = str(dict(entry) if isinstance(entry, Mapping) else entry)[:200]
            raise InputError(f"{where}: bad 'generate' entry {shown}: {exc}") from exc
    return specs


def load_dataset(path: str | Path) -> Dataset:
    """A dataset from a folder (with or without dataset.json), a dataset.json, or one frame."""
    path = Path(path)
    if path.is_file():
        manifest_path, root = path, path.parent
    elif path.is_dir():
        manifest_path, root = path / "dataset.json", path
    else:
        raise InputError(
            f"dataset {path} does not exist", hints=[Hint.fix_input("pass a folder (docs/eval.md)")]
        )
    if not manifest_path.exists():
        if (root / "annotations.json").exists():
            return _checked(Dataset(root.name, root, (root,)))
        found = tuple(sorted(p.parent for p in root.rglob("annotations.json")))
        if not found:
            raise InputError(
                f"{root} holds no dataset.json and no frame folder with annotations.json",
                hints=[Hint.fix_input("see docs/eval.md for the dataset format")],
            )
        return _checked(Dataset(root.name, root, found))
    manifest = _read_json(manifest_path)
    if not isinstance(manifest, Mapping):
        raise InputError(f"{manifest_path}: expected a JSON object")
    frames = manifest.get("frames")
    if frames is None:
        dirs = tuple(sorted(p.parent for p in root.rglob("annotations.json")))
    else:
        if not isinstance(frames, list) or not all(
            isinstance(f, str) and f.strip() for f in frames
        ):
            raise InputError(
                f"{manifest_path}: 'frames' must be a list of frame folder names, "
                f"got {type(frames).__name__}",
                hints=[Hint.fix_input("see docs/eval.md for the dataset format")],
            )
        dirs = tuple(root / f for f in frames)
    return _checked(
        Dataset(
            name=str(manifest.get("name", root.name)),
            root=root,
            frame_dirs=dirs,
            scenes=tuple(_scene_specs(manifest.get("generate", []), manifest_path)),
            thresholds=dict(manifest.get("thresholds", {})),
        )
    )


def _checked(dataset: Dataset) -> Dataset:
    """``dataset``, once every frame folder's queries.json reads as valid queries: a bad
    query fails the run before any model loads, not mid-way (or, worse, scored as a miss)."""
    for folder in dataset.frame_dirs:
        if (folder / "queries.json").is_file():
            _queries(_read_json(folder / "queries.json"), folder / "queries.json")
    return dataset


def _middlebury() -> tuple[np.ndarray, np.ndarray]:
    from skimage import data

    left, _, disparity = data.stereo_motorcycle()
    f, _, _, doffs, baseline_mm = MIDDLEBURY
    with np.errstate(invalid="ignore", divide="ignore"):
        depth = np.where(np.isfinite(disparity), f * baseline_mm / (disparity + doffs) / 1000, 0)
    return left, depth.astype(np.float32)


def _load_rgb(source: str, folder: Path) -> np.ndarray:
    if source.startswith("skimage:"):
        from skimage import data

        name = source.removeprefix("skimage:")
        if name == "stereo_motorcycle":
            return _middlebury()[0]
        loader = getattr(data, name, None)
        if loader is None:
            raise InputError(f"{folder}: scikit-image has no sample image '{name}'")
        image = np.asarray(loader())
        return image if image.ndim == 3 else np.repeat(image[:, :, None], 3, axis=2)
    return read_image(folder / source)


def _load_depth(source: str, folder: Path, scale: float) -> np.ndarray:
    if source == "skimage:stereo_motorcycle":
        return _middlebury()[1]
    return read_depth(folder / source, scale)


def _intrinsics(data: Mapping[str, Any], where: Path) -> CameraIntrinsics:
    try:
        if "k" in data:
            return CameraIntrinsics.from_camera_info(data)
        return CameraIntrinsics(
            float(data["fx"]),
            float(data["fy"]),
            float(data["cx"]),
            float(data["cy"]),
            int(data["width"]),
            int(data["height"]),
        )
    except (KeyError, ValueError, TypeError) as exc:
        raise InputError(f"{where}: expected fx, fy, cx, cy, width, height: {exc}") from exc


def _first(folder: Path, names: Sequence[str]) -> str | None:
    return next((n for n in names if (folder / n).exists()), None)


def _pose(data: Mapping[str, Any]) -> PoseTruth:
    def triple(key: str) -> tuple[float, float, float]:
        x, y, z = (float(v) for v in data[key])
        return (x, y, z)

    qx, qy, qz, qw = (float(v) for v in data["orientation"])
    visible = data.get("visible_centroid")
    return PoseTruth(
        shape=str(data.get("shape", "other")),
        position=triple("position"),
        orientation=(qx, qy, qz, qw),
        dimensions=triple("dimensions") if "dimensions" in data else (0.0, 0.0, 0.0),
        visible_centroid=None if visible is None else triple("visible_centroid"),
    )


def _objects(coco: Mapping[str, Any], height: int, width: int, where: Path) -> list[ObjectTruth]:
    names = {int(c["id"]): str(c["name"]) for c in coco.get("categories", [])}
    objects = []
    for row in coco.get("annotations", []):
        try:
            attributes = row.get("attributes", {})
            segmentation = row.get("segmentation")
            objects.append(
                ObjectTruth(
                    id=int(row["id"]),
                    label=names[int(row["category_id"])],
                    bbox=xywh_to_xyxy(row["bbox"]),
                    mask=None
                    if not segmentation
                    else decode_segmentation(segmentation, height, width),
                    colour=attributes.get("colour"),
                    pose=_pose(row["pose"]) if row.get("pose") else None,
                    occlusion=attributes.get("occlusion"),
                )
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise InputError(f"{where}: bad annotation {row.get('id', '?')}: {exc!r}") from exc
    return objects


def _as_tuple(value: Any) -> tuple[Any, ...]:
    if value is None:
        return ()
    return tuple(value) if isinstance(value, (list, tuple)) else (value,)


def query_skills() -> tuple[str, ...]:
    """The skills a query can name: those of the skill table that take a query alone."""
    import dataclasses

    from ..skills.registry import SKILLS

    names = []
    for name, spec in SKILLS.items():
        fields = dataclasses.fields(spec.args)
        required = {f.name for f in fields if f.default is dataclasses.MISSING}
        if required == {"query"}:
            names.append(name)
    return tuple(names)


def _queries(data: Any, where: Path) -> list[QueryCase]:
    from ..failures import FailureCode

    rows = data.get("queries", []) if isinstance(data, Mapping) else data
    if not isinstance(rows, list):
        raise InputError(f"{where}: 'queries': expected a list, got {type(rows).__name__}")
    skills = query_skills()
    cases = []
    for row in rows:
        try:
            if not isinstance(row, Mapping):
                raise ValueError(f"expected an object, got {type(row).__name__}")
            skill = row.get("skill", "find_object")
            if skill not in skills:
                raise ValueError(f"'skill': expected one of {', '.join(skills)}, got {skill!r}")
            failures = tuple(str(f) for f in _as_tuple(row.get("failure")))
            unknown = [f for f in failures if f not in FailureCode.__members__]
            if unknown:
                raise ValueError(f"'failure': unknown failure code {unknown[0]!r}")
            cases.append(
                QueryCase(
                    query=str(row["query"]),
                    targets=tuple(int(t) for t in _as_tuple(row.get("target"))),
                    failures=failures,
                    skill=skill,
                    kind=str(row.get("kind", "query")),
                )
            )
        except (KeyError, ValueError, TypeError) as exc:
            raise InputError(f"{where}: bad query {str(row)[:200]}: {exc}") from exc
    return cases


def load_frame_dir(folder: str | Path) -> EvalFrame:
    """One frame folder (see the module docstring)."""
    folder = Path(folder)
    meta = _read_json(folder / "frame.json") if (folder / "frame.json").exists() else {}
    rgb_source = meta.get("rgb") or _first(folder, ("rgb.png", "rgb.jpg", "rgb.jpeg"))
    if rgb_source is None:
        raise InputError(f"{folder}: no rgb.png (or an 'rgb' source in frame.json)")
    rgb = _load_rgb(str(rgb_source), folder)
    height, width = rgb.shape[:2]
    depth_source = meta.get("depth") or _first(folder, ("depth.png", "depth.npy"))
    depth = None
    if depth_source is not None:
        depth = _load_depth(str(depth_source), folder, float(meta.get("depth_scale", 0.001)))
    intrinsics = None
    if (folder / "intrinsics.json").exists():
        intrinsics = _intrinsics(_read_json(folder / "intrinsics.json"), folder / "intrinsics.json")
    elif depth is not None:
        raise InputError(f"{folder}: depth without intrinsics.json")
    try:
        frame = Frame(
            rgb, depth, intrinsics, str(meta.get("frame_id", "camera_color_optical_frame"))
        )
    except ValueError as exc:
        raise InputError(f"{folder}: {exc}") from exc
    coco = _read_json(folder / "annotations.json")
    # an older file's "detector_labels" is ignored: the text matcher maps names to labels
    categories = tuple(Category(str(c["name"])) for c in coco.get("categories", []))
    queries = _read_json(folder / "queries.json") if (folder / "queries.json").exists() else []
    feed = frozenset(meta.get("feed", ()))
    try:
        return EvalFrame(
            name=str(meta.get("name", folder.name)),
            frame=frame,
            objects=tuple(_objects(coco, height, width, folder / "annotations.json")),
            queries=tuple(_queries(queries, folder / "queries.json")),
            categories=categories,
            feed=feed,
            measure_detection=bool(meta.get("measure_detection", "boxes" not in feed)),
            overrides=tuple(str(s) for s in meta.get("set", ())),
            tags={"source": "files", **meta.get("tags", {})},
        )
    except ValueError as exc:
        raise InputError(f"{folder}: {exc}") from exc
