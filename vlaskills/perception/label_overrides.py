"""The reviewed link between detector labels and WordNet: what each built-in label denotes.

Read by :mod:`.lexicon` when it builds the relation table (at model pull) and
when it relates a word to a label outside the table. Synsets are named
``lemma.n.NN``: the NN-th noun sense of lemma in WordNet 3.1's ``index.noun``
(NLTK's spelling; WordNet 3.0 numbers can differ). A test resolves every name.

* :data:`LABEL_SYNSETS`: what a label's boxes contain. Several synsets where a
  detector's class covers things WordNet keeps apart: a COCO "cup" box holds
  mugs (WordNet: mug and cup are cousins under container), coffee cups and
  teacups, Open Images' "Coffee cup" boxes mugs too, its "Footwear" shoes.
* :data:`LABEL_PARENTS`: labels WordNet has no lemma for, as a kind of
  something it has ("sports ball" is a kind of ball).
* :data:`EXTRA_HYPERNYMS`: edges WordNet lacks that everyday speech assumes
  (a mug is a cup, a kitten is a cat).
* :data:`PAIR_OVERRIDES`: (word, label) verdicts where WordNet misleads:
  "dog" is also a frankfurter, "tv" and "Computer monitor" are different
  devices (related, never the same).
* :data:`GENERIC_LABELS`: catch-all and shape labels ("object", "cylinder"):
  they satisfy a query only when the query says that word, never as a kind
  of a specific noun, never through embedding similarity.
"""

from __future__ import annotations

from collections.abc import Mapping

__all__ = [
    "BUILTIN_LABELS",
    "COCO80_LABELS",
    "DROPPED_HYPERNYMS",
    "EXTRA_HYPERNYMS",
    "GENERIC_LABELS",
    "LABEL_PARENTS",
    "LABEL_SYNSETS",
    "OIDV4_LABELS",
    "PAIR_OVERRIDES",
    "SHAPE_LABELS",
    "label_key",
    "pair_override",
]

OIDV4_LABELS = (
    "Bicycle", "Boot", "Laptop", "Person", "Chair", "Cattle", "Desk", "Cat", "Computer mouse",
    "Computer monitor", "Box", "Mug", "Coffee cup", "Stationary bicycle", "Table", "Bottle",
    "High heels", "Vehicle", "Footwear", "Dog", "Book", "Camera", "Car",
)  # fmt: skip
COCO80_LABELS = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat",
    "traffic light", "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog",
    "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella",
    "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball", "kite",
    "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket", "bottle",
    "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple", "sandwich",
    "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch",
    "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote",
    "keyboard", "cell phone", "microwave", "oven", "toaster", "sink", "refrigerator", "book",
    "clock", "vase", "scissors", "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip
# The depth_objects detector's class-agnostic vocabulary (vlaskills.perception.shapes).
SHAPE_LABELS = ("object", "box", "cylinder", "sphere")
# The labels the pulled table covers (keys are label_key spellings).
BUILTIN_LABELS = tuple(
    dict.fromkeys(label.lower() for label in OIDV4_LABELS + COCO80_LABELS + SHAPE_LABELS)
)


def label_key(label: str) -> str:
    """A label's table key: lower case, single spaces ("Computer  Mouse" → "computer mouse")."""
    return " ".join(label.lower().replace("-", " ").split())


LABEL_SYNSETS: Mapping[str, tuple[str, ...]] = {
    # Open Images (the SSD)
    "bicycle": ("bicycle.n.01",),
    "boot": ("boot.n.01",),
    "laptop": ("laptop.n.01",),
    "person": ("person.n.01",),
    "chair": ("chair.n.01",),
    "cattle": ("cattle.n.01", "cow.n.01"),  # the class boxes any cow or bull
    "desk": ("desk.n.01",),
    "cat": ("cat.n.01",),
    "computer mouse": ("mouse.n.04",),
    "computer monitor": ("computer_monitor.n.01", "monitor.n.04", "computer_screen.n.01"),
    "box": ("box.n.01",),
    "mug": ("mug.n.04",),
    "coffee cup": ("coffee_cup.n.01", "mug.n.04"),  # the SSD boxes mugs as Coffee cup
    "stationary bicycle": ("exercise_bike.n.01",),
    "table": ("table.n.02",),
    "bottle": ("bottle.n.01",),
    "vehicle": ("vehicle.n.01",),
    "footwear": ("footwear.n.01", "footwear.n.02", "shoe.n.01"),  # boxes shoes of any kind
    "dog": ("dog.n.01",),
    "book": ("book.n.02",),
    "camera": ("camera.n.01",),
    "car": ("car.n.01",),
    # COCO
    "motorcycle": ("motorcycle.n.01",),
    "airplane": ("airplane.n.01",),
    "bus": ("bus.n.01",),
    "train": ("train.n.01",),
    "truck": ("truck.n.01",),
    "boat": ("boat.n.01",),
    "traffic light": ("traffic_light.n.01",),
    "fire hydrant": ("fire_hydrant.n.01",),
    "parking meter": ("parking_meter.n.01",),
    "bench": ("bench.n.01",),
    "bird": ("bird.n.01",),
    "horse": ("horse.n.01",),
    "sheep": ("sheep.n.01",),
    "cow": ("cow.n.01", "cattle.n.01"),  # COCO's cow is any bovine, as Open Images' Cattle
    "elephant": ("elephant.n.01",),
    "bear": ("bear.n.01",),
    "zebra": ("zebra.n.01",),
    "giraffe": ("giraffe.n.01",),
    "backpack": ("backpack.n.01",),
    "umbrella": ("umbrella.n.01",),
    "handbag": ("handbag.n.01",),
    "tie": ("tie.n.01",),
    "suitcase": ("suitcase.n.01",),
    "frisbee": ("frisbee.n.01",),
    "skis": ("ski.n.01",),
    "snowboard": ("snowboard.n.01",),
    "kite": ("kite.n.03",),
    "baseball bat": ("baseball_bat.n.01",),
    "baseball glove": ("baseball_glove.n.01",),
    "skateboard": ("skateboard.n.01",),
    "surfboard": ("surfboard.n.01",),
    "tennis racket": ("tennis_racket.n.01",),
    "wine glass": ("wineglass.n.01",),
    # a COCO cup box covers mugs, coffee cups and teacups alike (and the fusion
    # detector files Open Images' Mug and Coffee cup under it)
    "cup": ("cup.n.01", "mug.n.04", "coffee_cup.n.01", "teacup.n.02"),
    "fork": ("fork.n.01",),
    "knife": ("knife.n.01",),
    "spoon": ("spoon.n.01",),
    "bowl": ("bowl.n.01", "bowl.n.03"),
    "banana": ("banana.n.02",),
    "apple": ("apple.n.01",),
    "sandwich": ("sandwich.n.01",),
    "orange": ("orange.n.01",),
    "broccoli": ("broccoli.n.02",),
    "carrot": ("carrot.n.03", "carrot.n.01"),
    "hot dog": ("hot_dog.n.02", "hot_dog.n.03"),
    "pizza": ("pizza.n.01",),
    "donut": ("donut.n.01",),
    "cake": ("cake.n.03",),
    "couch": ("couch.n.01",),
    "potted plant": ("pot_plant.n.01",),
    "bed": ("bed.n.01",),
    "dining table": ("dining_table.n.01",),
    "toilet": ("toilet.n.02",),
    "tv": ("tv.n.02",),
    "mouse": ("mouse.n.04",),  # the computer mouse, not the rodent
    "remote": ("remote.n.01",),
    "keyboard": ("keyboard.n.01",),
    "cell phone": ("cellular_telephone.n.01",),
    "microwave": ("microwave.n.02",),
    "oven": ("oven.n.01",),
    "toaster": ("toaster.n.02",),
    "sink": ("sink.n.01",),
    "refrigerator": ("refrigerator.n.01",),
    "clock": ("clock.n.01",),
    "vase": ("vase.n.01",),
    "scissors": ("scissors.n.01",),
    "teddy bear": ("teddy_bear.n.01",),
    "hair drier": ("hair_drier.n.01",),
    "toothbrush": ("toothbrush.n.01",),
    # depth_objects: solids, not things (a box is the Open Images label's box.n.01).
    # "object" is the catch-all: no synset, so no word but "object" itself names it
    # (object.n.01 is an ancestor of every thing: it would relate to every noun)
    "object": (),
    "cylinder": ("cylinder.n.01", "cylinder.n.02"),  # the solid, the surface
    "sphere": ("sphere.n.02", "sphere.n.05"),  # a spherical artifact, the solid
}

LABEL_PARENTS: Mapping[str, tuple[str, ...]] = {
    "high heels": ("shoe.n.01",),
    "sports ball": ("ball.n.01",),
    "stop sign": ("street_sign.n.01",),
}

EXTRA_HYPERNYMS: tuple[tuple[str, str], ...] = (
    ("mug.n.04", "cup.n.01"),
    ("kitten.n.01", "cat.n.01"),
    ("puppy.n.01", "dog.n.01"),
    # shapes a depth detector sees: a can, a bottle, a cup is a cylinder; a ball a
    # sphere; a package a box (from the word's side the shape label is more general)
    ("can.n.01", "cylinder.n.01"),
    ("bottle.n.01", "cylinder.n.01"),
    ("cup.n.01", "cylinder.n.01"),
    ("ball.n.01", "sphere.n.05"),
    ("package.n.02", "box.n.01"),
)

# WordNet files wheeled vehicles under "container" too: bicycles would be cousins of cups.
DROPPED_HYPERNYMS: tuple[tuple[str, str], ...] = (("wheeled_vehicle.n.01", "container.n.01"),)

# (word lemma key, label key) → relation ("same", "hyponym", "hypernym", "related"),
# or "" for none at all.
PAIR_OVERRIDES: Mapping[tuple[str, str], str] = {
    ("motorbike", "motorcycle"): "same",  # WordNet: a light motorcycle
    ("people", "person"): "same",  # WordNet files "people" as a group
    ("human", "person"): "same",
    ("human_being", "person"): "same",
    ("coffee_mug", "mug"): "same",  # Mug boxes are coffee mugs; WordNet: a kind of mug
    ("coffee_mug", "cup"): "same",
    ("coffee_mug", "coffee cup"): "same",
    ("notebook_computer", "laptop"): "same",  # WordNet keeps them apart; nobody else does
    ("dog", "hot dog"): "",  # WordNet's "dog" sense 5 is a frankfurter
    ("dogs", "hot dog"): "",
    ("pot", "toilet"): "",  # slang senses ranked before the cooking pot's kin
    ("throne", "toilet"): "",
    ("lumber", "baseball bat"): "",
    ("brute", "dog"): "",
    ("plate", "frisbee"): "",
    ("grip", "suitcase"): "",
    ("tv", "computer monitor"): "related",  # different devices; WordNet's paths differ
    ("television", "computer monitor"): "related",
    ("monitor", "tv"): "related",
    ("computer_monitor", "tv"): "related",
}

GENERIC_LABELS = frozenset(
    {"object", "objects", "thing", "item", "stuff", "entity", "artifact", "artefact", "shape",
     "blob", "cylinder", "cube", "cuboid", "sphere", "disc", "disk", "cone", "prism", "unknown"}
)  # fmt: skip
# Shape-like labels an embedding fallback must never produce either: "a tetrapak" is
# not a Box because the words sound alike.
EMBEDDING_EXCLUDED = GENERIC_LABELS | {"box", "container", "bag", "ball"}


def pair_override(lemma: str, label: str) -> str | None:
    """The reviewed verdict for a (lemma key, label key) pair: a relation, "" (none) or None."""
    return PAIR_OVERRIDES.get((lemma, label_key(label)))
