"""The report's PNG plots (matplotlib, Agg backend: no display needed).

- ``pose_error_vs_distance.png``: position error against camera distance, per noise preset;
- ``pose_error_vs_noise.png``: error distributions per noise preset (box plots);
- ``pose_error_vs_occlusion.png``: position error against the occluded fraction;
- ``query_outcomes.png``: the outcome mix of each query kind.

Every posed object is plotted (no range or occlusion cut); lines are binned medians.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..failures import BackendError
from ..hints import Hint
from .metrics import OUTCOMES
from .runner import EvalRun, PoseRecord, noise_of

__all__ = ["write_plots"]

_NOISE_ORDER = ("none", "low", "realistic", "heavy")
_OUTCOME_COLOURS = ("#2e7d32", "#81c784", "#c62828", "#ef6c00", "#6a1b9a")
_ERRORS: tuple[tuple[str, str], ...] = (
    ("surface_error_mm", "estimate_pose vs true visible-surface centroid"),
    ("shape_centre_error_mm", "shape-aware centre vs true centre"),
    ("centre_error_mm", "estimate_pose vs true centre (by design)"),
)


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise BackendError(
            "the eval report's plots need matplotlib",
            hints=[Hint.fix_setup("pip install 'vlaskills[eval]'", "install the eval extra")],
        ) from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _noises(poses: Sequence[PoseRecord]) -> list[str]:
    present = {noise_of(p) for p in poses}
    return [n for n in _NOISE_ORDER if n in present] + sorted(present - set(_NOISE_ORDER))


def _binned(x: np.ndarray, y: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centres, medians = [], []
    for low, high in itertools.pairwise(edges):
        inside = (x >= low) & (x < high)
        if inside.sum() >= 3:
            centres.append((low + high) / 2)
            medians.append(float(np.median(y[inside])))
    return np.array(centres), np.array(medians)


def _scatter_panels(
    run: EvalRun,
    x_of: Callable[[PoseRecord], float],
    edges: np.ndarray,
    xlabel: str,
    title: str,
    path: Path,
) -> Path:
    plt = _pyplot()
    poses = [p for p in run.poses if p.failure is None]
    fig, axes = plt.subplots(1, len(_ERRORS), figsize=(15, 4.6), sharey=True)
    colours = plt.get_cmap("viridis")
    noises = _noises(poses)
    for ax, (field, label) in zip(axes, _ERRORS, strict=True):
        for i, noise in enumerate(noises):
            rows = [p for p in poses if noise_of(p) == noise and getattr(p, field) is not None]
            if not rows:
                continue
            x = np.array([x_of(p) for p in rows])
            y = np.maximum(np.array([getattr(p, field) for p in rows]), 0.01)
            colour = colours(i / max(len(noises) - 1, 1))
            ax.scatter(x, y, s=9, alpha=0.35, color=colour)
            bx, by = _binned(x, y, edges)
            ax.plot(bx, by, "-o", color=colour, lw=2, ms=4, label=f"{noise} (median)")
        ax.set_yscale("log")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel(xlabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("position error (mm, log scale; < 0.01 drawn at 0.01)")
    axes[0].legend(title="depth noise", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _noise_boxes(run: EvalRun, path: Path) -> Path:
    plt = _pyplot()
    poses = [p for p in run.poses if p.failure is None]
    noises = _noises(poses)
    panels: tuple[tuple[tuple[str, ...], str], ...] = (
        (("surface_error_mm",), "surface centroid error (mm)"),
        (("shape_centre_error_mm",), "shape-aware centre error (mm)"),
        (
            ("principal_axis_error_deg", "fitted_axis_error_deg"),
            "axis error (deg): PCA major of elongated objects | fitted cylinder axis",
        ),
    )
    sigmas = []
    for n in noises:
        values = [float(p.tags.get("sigma_at_1m_mm", 0.0)) for p in poses if noise_of(p) == n]
        sigmas.append(values[0] if values else 0.0)
    fig, axes = plt.subplots(1, len(panels), figsize=(15, 4.8))
    for ax, (fields, label) in zip(axes, panels, strict=True):
        width = 0.8 / len(fields)
        for k, field in enumerate(fields):
            data = [
                [
                    getattr(p, field)
                    for p in poses
                    if noise_of(p) == n and getattr(p, field) is not None
                ]
                for n in noises
            ]
            positions = np.arange(1, len(noises) + 1) + (k - (len(fields) - 1) / 2) * width
            parts = ax.boxplot(
                [d if d else [np.nan] for d in data],
                positions=positions,
                widths=width * 0.9,
                showfliers=False,
                patch_artist=True,
            )
            for box in parts["boxes"]:
                box.set_facecolor(("#90caf9", "#ffcc80")[k % 2])
        ax.set_xticks(range(1, len(noises) + 1))
        ax.set_xticklabels(
            [f"{n}\nσ(1 m)={s:g} mm" for n, s in zip(noises, sigmas, strict=True)], fontsize=8
        )
        ax.set_title(label, fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
        if len(fields) > 1:
            from matplotlib.patches import Patch

            names = ("PCA major axis (estimate_pose)", "fitted cylinder axis")
            patches = [
                Patch(facecolor=c, label=n)
                for c, n in zip(("#90caf9", "#ffcc80"), names, strict=True)
            ]
            ax.legend(handles=patches, fontsize=8)
    fig.suptitle("Pose error vs depth noise (all objects; boxes: quartiles, whiskers: 1.5 IQR)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _outcome_bars(run: EvalRun, path: Path) -> Path:
    plt = _pyplot()
    kinds = sorted({q.kind for q in run.queries})
    counts = np.array(
        [
            [sum(1 for q in run.queries if q.kind == k and q.outcome == o) for o in OUTCOMES]
            for k in kinds
        ],
        float,
    )
    totals = np.maximum(counts.sum(axis=1, keepdims=True), 1)
    shares = counts / totals
    fig, ax = plt.subplots(figsize=(10, 0.5 * len(kinds) + 1.8))
    left = np.zeros(len(kinds))
    for j, outcome in enumerate(OUTCOMES):
        ax.barh(
            kinds,
            shares[:, j],
            left=left,
            color=_OUTCOME_COLOURS[j],
            label=outcome.replace("_", " "),
        )
        left += shares[:, j]
    for i, total in enumerate(counts.sum(axis=1)):
        ax.text(1.01, i, f"n={int(total)}", va="center", fontsize=8)
    ax.set_xlim(0, 1.12)
    ax.set_xlabel("share of queries")
    ax.legend(ncol=5, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    ax.set_title("Query outcomes by kind (green: correct)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(run: EvalRun, folder: Path) -> list[Path]:
    """Write the plots that have data; returns their paths."""
    written = []
    if any(p.failure is None for p in run.poses):
        written.append(
            _scatter_panels(
                run,
                lambda p: p.distance_m,
                np.arange(0.4, 1.7, 0.1),
                "distance to the object's centre (m)",
                "Position error vs distance",
                folder / "pose_error_vs_distance.png",
            )
        )
        written.append(_noise_boxes(run, folder / "pose_error_vs_noise.png"))
        written.append(
            _scatter_panels(
                run,
                lambda p: p.occlusion,
                np.array([0.0, 0.05, 0.15, 0.3, 0.45, 0.6, 0.8, 1.0]),
                "occluded fraction of the silhouette",
                "Position error vs occlusion",
                folder / "pose_error_vs_occlusion.png",
            )
        )
    if run.queries:
        written.append(_outcome_bars(run, folder / "query_outcomes.png"))
    return written
