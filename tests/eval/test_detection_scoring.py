"""Detection scoring: which detector labels are an object's class, and per-class recall.

The labels that count as a class are the text matcher's non-weak matches of the
class name on the detector's vocabulary (a more general label, "vehicle" for a
motorcycle, is not the class); nothing in the annotation files decides it.
"""

from types import SimpleNamespace

import numpy as np

from vlaskills.config import DetectionConfig
from vlaskills.eval.cases import Category, EvalFrame, ObjectTruth
from vlaskills.eval.report import summarise, to_markdown
from vlaskills.eval.runner import EvalRun, _detections, class_labels
from vlaskills.types import Detections, Frame, TextMatch

VOCABULARY = ("motorcycle", "bicycle", "vehicle", "bottle", "box", "person")
# what a WordNet matcher says: the class itself, or a more general (weak) label
RELATIONS = {
    "motorcycle": [("motorcycle", "exact"), ("vehicle", "hypernym")],
    "bicycle": [("bicycle", "exact"), ("vehicle", "hypernym")],
    "rocket": [("vehicle", "hypernym")],
    "bottle": [("bottle", "exact")],
    "box": [("box", "exact")],
}


class FakeMatcher:
    def load(self):
        pass

    def match(self, query, vocabulary):
        return tuple(
            TextMatch(query, label, 1.0, method)
            for label, method in RELATIONS.get(query, [])
            if label in vocabulary
        )


class FakeDetector:
    vocabulary = VOCABULARY

    def __init__(self, rows):
        self.rows = rows

    def load(self):
        pass

    def detect(self, rgb, prompts=None):
        return Detections(
            np.array([r[2] for r in self.rows], np.float32).reshape(-1, 4),
            np.array([r[1] for r in self.rows], np.float32),
            tuple(r[0] for r in self.rows),
        )


def _perception(rows):
    return SimpleNamespace(
        detector=FakeDetector(rows),
        text_matcher=FakeMatcher(),
        config=SimpleNamespace(detection=DetectionConfig(score_threshold=0.35)),
    )


OBJECTS = (
    ObjectTruth(1, "motorcycle", (100, 100, 300, 300)),
    ObjectTruth(2, "box", (400, 10, 440, 40)),
    ObjectTruth(3, "box", (450, 10, 490, 40)),
    ObjectTruth(4, "bottle", (500, 10, 510, 40)),
    ObjectTruth(5, "rocket", (10, 300, 60, 400)),
    ObjectTruth(6, "door", (10, 10, 60, 200)),
)


def _case(name="shelf"):
    return EvalFrame(
        name=name,
        frame=Frame(rgb=np.zeros((480, 640, 3), np.uint8)),
        objects=OBJECTS,
        categories=tuple(Category(n) for n in ("motorcycle", "box", "bottle", "rocket", "door")),
        measure_detection=True,
        tags={"source": "real"},
    )


def test_class_labels_are_the_matchers_non_weak_matches():
    labels = class_labels(["motorcycle", "rocket", "door", "box"], VOCABULARY, _perception([]))
    assert labels == {
        "motorcycle": {"motorcycle"},  # "vehicle" is more general: not the class
        "rocket": frozenset(),  # only a weak label: a class the detector does not know
        "door": frozenset(),
        "box": {"box"},
    }
    # an open-vocabulary detector is prompted with the names themselves
    assert class_labels(["door"], None, _perception([])) == {"door": {"door"}}


def test_a_more_general_label_neither_matches_nor_makes_the_class_known():
    rows = [
        ("vehicle", 0.9, (100, 100, 300, 300)),  # on the motorcycle, but only "vehicle"
        ("vehicle", 0.8, (10, 300, 60, 400)),  # on the rocket
        ("box", 0.7, (400, 10, 440, 40)),
        ("person", 0.6, (300, 300, 400, 470)),  # nothing there
        ("bottle", 0.2, (500, 10, 510, 40)),  # below the score threshold
    ]
    record = _detections(_case(), _perception(rows))
    assert (record.true_positives, record.false_positives, record.missed) == (1, 3, 5)
    # known: motorcycle, 2 boxes, bottle; the rocket and the door have no label
    assert record.missed_in_vocabulary == 3
    by_id = {o.object_id: o for o in record.objects}
    assert by_id[2].detected and not by_id[1].detected
    assert by_id[1].labels == ("motorcycle",) and not by_id[5].known and not by_id[6].known


def test_summary_reports_recall_per_class_and_over_known_classes():
    rows = [("motorcycle", 0.9, (100, 100, 300, 300)), ("box", 0.7, (400, 10, 440, 40))]
    run = EvalRun("d", detections=[_detections(_case(), _perception(rows))], score_threshold=0.35)
    detection = summarise(run)["detection"]
    assert detection["objects"] == 6 and detection["known_objects"] == 4
    assert detection["recall"] == round(2 / 6, 4)
    assert detection["recall_in_vocabulary"] == 0.5
    assert detection["precision"] == 1.0
    assert detection["by_class"]["box"] == {
        "objects": 2,
        "detected": 1,
        "recall": 0.5,
        "known": True,
        "labels": ["box"],
    }
    assert detection["by_class"]["rocket"]["known"] is False
    assert detection["by_class"]["rocket"]["recall"] == 0.0
    frame = detection["by_frame"]["shelf"]
    assert frame["recall"] == round(2 / 6, 4) and frame["recall_in_vocabulary"] == 0.5
    assert {m["object"] for m in frame["missed_objects"]} == {3, 4, 5, 6}
    text = to_markdown(summarise(run))
    assert "| box | 2 | 1 | 0.5 | box |" in text
    assert "| rocket | 1 | 0 | 0 | none (unknown class) |" in text
