"""Measure detector sets on the labelled real frames and fit the fusion's score calibration.

    .venv/bin/python scripts/tune_detectors.py [--frames eval/real] [--out docs/detectors.md]

For every member detector, its raw candidates on every labelled real frame
(eval/real/*) are computed once. Then, leaving each frame out in turn:
the member's calibration (Platt scaling: logistic regression of "this box is
a true positive" on the logit of its score) and the score threshold (the
lowest that keeps precision ≥ the target on the other frames) are fitted on
the other frames, and the held-out frame is scored with them. A detection is
a true positive when its box overlaps an unmatched labelled object of a class
the label means (IoU ≥ 0.5; the text matcher's non-weak matches decide what a
label means — the same mapping the skills use). Recall counts the objects whose
class some label of the detector set means.

Prints a markdown table (and writes it with --out): per detector set,
held-out recall and precision. Timings are `vlaskills bench`'s job.
"""

from __future__ import annotations

import argparse
import pickle
from pathlib import Path

import numpy as np
from sklearn.linear_model import LogisticRegression

from vlaskills.config import load_config
from vlaskills.eval.dataset import load_frame_dir
from vlaskills.eval.metrics import match_detections
from vlaskills.perception.boxes import select
from vlaskills.perception_plugins.fusion import FusionParams, fuse, harmonise
from vlaskills.runtime import Perception
from vlaskills.types import Detections

MEMBERS = ("nanodet", "centernet", "mobilenet_ssd")
SETS = (
    ("nanodet",),
    ("centernet",),
    ("mobilenet_ssd",),
    ("nanodet", "mobilenet_ssd"),
    ("centernet", "mobilenet_ssd"),
    ("nanodet", "centernet"),
    ("nanodet", "centernet", "mobilenet_ssd"),
)
FLOOR = 0.05
TARGET_PRECISION = 0.8
FIXED_THRESHOLD = 0.35  # the default detection.score_threshold
NMS_IOU = 0.45
MAX_DETECTIONS = 20


def _accepts(perception: Perception, names: set[str], vocabulary: tuple[str, ...]) -> dict:
    matcher = perception.text_matcher
    matcher.load()
    return {n: {m.label for m in matcher.match(n, vocabulary) if not m.is_weak} for n in names}


def _score(frames, raw, members, calibration, threshold, accepts):
    """(true positives, detections kept, known objects) summed over ``frames``."""
    params = FusionParams(members=members, calibration=calibration)
    tp = kept = known = 0
    for name, frame in frames.items():
        fused = fuse([(m, raw[m][name]) for m in members], params)
        found = select(fused, threshold, NMS_IOU, MAX_DETECTIONS)
        match = match_detections(found.xyxy, found.scores, found.labels, frame.objects, accepts)
        tp += len(match.true_positives)
        kept += len(found)
        known += sum(1 for o in frame.objects if accepts.get(o.label))
    return tp, kept, known


def _member_examples(frames, raw, member, accepts):
    """(logit of score, is a true positive) for a member's own NMS'd detections."""
    xs, ys = [], []
    for name, frame in frames.items():
        own = fuse([(member, raw[member][name])], FusionParams(members=(member,)))
        own = select(own, FLOOR, NMS_IOU, MAX_DETECTIONS)
        match = match_detections(own.xyxy, own.scores, own.labels, frame.objects, accepts)
        hits = {i for i, _ in match.true_positives}
        s = np.clip(own.scores, 1e-4, 1 - 1e-4)
        xs.extend(np.log(s / (1 - s)))
        ys.extend(i in hits for i in range(len(own)))
    return np.asarray(xs)[:, None], np.asarray(ys)


def fit_calibration(frames, raw, members, accepts):
    calibration = {}
    for member in members:
        x, y = _member_examples(frames, raw, member, accepts)
        if y.sum() < 2 or (~y).sum() < 2:
            continue
        model = LogisticRegression(C=1.0).fit(x, y)
        calibration[member] = (float(model.coef_[0, 0]), float(model.intercept_[0]))
    return calibration


def fit_threshold(frames, raw, members, calibration, accepts):
    """The lowest threshold whose precision on ``frames`` reaches the target."""
    for threshold in np.arange(0.10, 0.91, 0.01):
        tp, kept, _ = _score(frames, raw, members, calibration, float(threshold), accepts)
        if kept and tp / kept >= TARGET_PRECISION:
            return float(threshold)
    return 0.9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", default="eval/real")
    parser.add_argument("--out", default="")
    parser.add_argument("--cache", default="build/tune_detectors.pkl", help="raw candidates")
    parser.add_argument("--verbose", action="store_true", help="per-frame matches")
    parser.add_argument("--threshold", type=float, default=FIXED_THRESHOLD, help="fixed one")
    args = parser.parse_args()
    frames = {p.name: load_frame_dir(p) for p in sorted(Path(args.frames).iterdir()) if p.is_dir()}
    perception = Perception(load_config())
    cache = Path(args.cache)
    raw: dict[str, dict[str, Detections]] = {}
    if cache.is_file():
        raw = pickle.loads(cache.read_bytes())
    for member in (m for m in MEMBERS if m not in raw):
        overrides = [f"detector.backend={member}", f"detector.{member}.candidate_threshold={FLOOR}"]
        detector = perception.registry.create(
            "detector", load_config(None, overrides).detector, perception.models
        )
        detector.load()
        raw[member] = {n: detector.detect(f.frame.rgb) for n, f in frames.items()}
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_bytes(pickle.dumps(raw))
    # calibration is monotonic, so each member's own NMS is done once, before any fit
    raw = {
        m: {n: fuse([(m, d)], FusionParams(members=(m,)))[:300] for n, d in per.items()}
        for m, per in raw.items()
    }
    vocabulary = tuple(
        dict.fromkeys(harmonise(v) for m in MEMBERS for v in raw_vocab(perception, m))
    )
    names = {o.label for f in frames.values() for o in f.objects}
    accepts = _accepts(perception, names, vocabulary)
    if args.verbose:
        print({n: sorted(a) for n, a in accepts.items()})
        _report(frames, raw, MEMBERS, accepts)
    rows = []
    for members in SETS:
        totals = [0, 0, 0]
        for held in frames:
            train = {n: f for n, f in frames.items() if n != held}
            calibration = fit_calibration(train, raw, members, accepts)
            threshold = fit_threshold(train, raw, members, calibration, accepts)
            tp, kept, known = _score(
                {held: frames[held]}, raw, members, calibration, threshold, accepts
            )
            totals = [a + b for a, b in zip(totals, (tp, kept, known), strict=True)]
        calibration = fit_calibration(frames, raw, members, accepts)
        threshold = fit_threshold(frames, raw, members, calibration, accepts)
        tp, kept, known = totals
        fixed = [0, 0, 0]
        for held in frames:
            train = {n: f for n, f in frames.items() if n != held}
            cal = fit_calibration(train, raw, members, accepts)
            got = _score({held: frames[held]}, raw, members, cal, args.threshold, accepts)
            fixed = [a + b for a, b in zip(fixed, got, strict=True)]
        rows.append(
            (
                "+".join(members),
                tp / known if known else float("nan"),
                tp / kept if kept else float("nan"),
                fixed[0] / fixed[2] if fixed[2] else float("nan"),
                fixed[0] / fixed[1] if fixed[1] else float("nan"),
                known,
                threshold,
                calibration,
            )
        )
    lines = [
        "| detector set | held-out recall / precision (fitted threshold) | "
        f"held-out recall / precision (threshold {args.threshold}) | known objects | "
        "threshold (all frames) | calibration (scale, offset) |",
        "|---|---|---|---|---|---|",
    ]
    for name, recall, precision, recall_f, precision_f, known, threshold, cal in rows:
        fitted = ", ".join(f"{m}: ({a:.2f}, {b:.2f})" for m, (a, b) in cal.items())
        lines.append(
            f"| {name} | {recall:.2f} / {precision:.2f} | {recall_f:.2f} / {precision_f:.2f} | "
            f"{known} | {threshold:.2f} | {fitted} |"
        )
    table = "\n".join(lines)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")


def _report(frames, raw, members, accepts) -> None:
    params = FusionParams(members=members)
    for name, frame in frames.items():
        fused = select(fuse([(m, raw[m][name]) for m in members], params), 0.1, NMS_IOU, 30)
        match = match_detections(fused.xyxy, fused.scores, fused.labels, frame.objects, accepts)
        hit = dict(match.true_positives)
        print(name)
        for i in range(len(fused)):
            obj = hit.get(i)
            print(
                f"  {fused.labels[i]:>14} {fused.scores[i]:.2f} {fused.data['source'][i]:>22} "
                f"{'TP ' + frame.object(obj).label if obj else 'FP'}"
            )
        missed = [frame.object(i).label for i in match.missed if accepts.get(frame.object(i).label)]
        print("  missed known:", missed)


def raw_vocab(perception: Perception, member: str) -> tuple[str, ...]:
    detector = perception.registry.create(
        "detector", load_config(None, [f"detector.backend={member}"]).detector, perception.models
    )
    return tuple(detector.vocabulary or ())


if __name__ == "__main__":
    main()
