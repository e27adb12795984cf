"""WordNet nouns and how a word relates to a detector's label: same, kind of, more general, related.

Two layers over :class:`~.wordnet.WordNet` (the reader of WordNet 3.1's
noun files, about a second to parse, so no query path does it while a table
will do):

* :func:`build_table` runs at ``vlaskills models pull wordnet_lexicon``: for
  every noun lemma (and the irregular plurals of :data:`IRREGULAR_PLURALS`) it
  stores its relation to every built-in label (:mod:`.label_overrides`) in a
  compact JSON :class:`Lexicon` loads in tens of milliseconds. Labels outside
  the table (a third-party vocabulary) are related on demand through the same
  :func:`relate` on a :class:`WordNet` read once and kept in memory (about a
  second, once per process). A label WordNet cannot place at all ("red blob")
  is a kind of the query only when its last words are the query ("blob").

Relations (:class:`Relation`), from the query word's side:

* ``same``: a sense of the word is one of the label's synsets.
* ``hyponym``: the label is a kind of the word ("animal" → cat).
* ``hypernym``: the label is more general ("motorcycle" → Vehicle): weak.
* ``related``: a sibling or cousin — both are within :data:`RELATED_STEPS`
  hypernym steps of a common ancestor at least :data:`RELATED_MIN_DEPTH` deep
  ("motorcycle" / bicycle under wheeled vehicle, "dog" / cat under carnivore).
  Never a match; evidence and substitutes only.

Senses: only senses a camera can see count (lexicographer files in
:data:`CONCRETE_LEXNAMES`, or a reviewed label's synset: a traffic light is
"communication" in WordNet). ``same`` and ``hyponym`` may come from the first
:data:`MATCH_SENSES` of them, or a later one the word names first ("mouse" is
the computer mouse's name; "machine", sense 6, is not the car's); the
reviewed :data:`~.label_overrides.PAIR_OVERRIDES` veto the rest ("dog" is
also a frankfurter in WordNet). ``hypernym`` and ``related`` come only from
the senses that are built-in labels' synsets, else from the first concrete
sense, so "monitor" (sense 1: a person) brings no Person. Each
:class:`LabelRelation` says which sense (1-based, WordNet's order) it came
from, so a caller can tell that "bike" names two different labels.

Extra reviewed edges: :data:`~.label_overrides.EXTRA_HYPERNYMS` (a mug is a
cup) and :data:`~.label_overrides.DROPPED_HYPERNYMS` (a wheeled vehicle is
no container). The table records :func:`review_digest`; a table built from
other rules or another review is refused with the command that rebuilds it.
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from ..failures import ModelMissingError
from . import label_overrides as overrides
from . import wordnet as wordnet_module
from .wordnet import IRREGULAR_PLURALS, WordNet, base_forms, lemma_key

__all__ = [
    "LabelRelation",
    "LabelSpec",
    "Lexicon",
    "Relation",
    "build_table",
    "label_spec",
    "open_wordnet",
    "relate",
    "review_digest",
    "word_senses",
]

TABLE = "lexicon.json"
TABLE_FORMAT = 1
# Siblings are 1 + 1 steps apart through their parent, cousins 2 + 2 (dog / cat
# under carnivore); at most RELATED_SIDE steps on either side. Further is "unrelated".
RELATED_STEPS = 4
RELATED_SIDE = 3
# Minimum depth (hypernym steps below "entity") of the common ancestor of a
# related pair: "artifact" (depth 4) or "whole" (3) relate everything.
RELATED_MIN_DEPTH = 6
# Lexicographer files of things a detector boxes (WordNet's lexnames):
# 03 Tops (person, animal), 05 animal, 06 artifact, 08 body, 13 food,
# 17 natural object, 18 person, 20 plant.
CONCRETE_LEXNAMES = frozenset({3, 5, 6, 8, 13, 17, 18, 20})
# Rarer senses match only through their own name: "machine" (sense 6: a car),
# "wheel" (7: a bicycle), "can" (5: a toilet) do not.
MATCH_SENSES = 3


class Relation(StrEnum):
    SAME = "same"
    HYPONYM = "hyponym"  # the label is a kind of the word
    HYPERNYM = "hypernym"  # the label is more general than the word
    RELATED = "related"  # a sibling or cousin: a different thing

    @property
    def is_match(self) -> bool:
        return self in (Relation.SAME, Relation.HYPONYM)


_CODE = {Relation.SAME: "s", Relation.HYPONYM: "o", Relation.HYPERNYM: "e", Relation.RELATED: "r"}
_RELATION_OF = {code: relation for relation, code in _CODE.items()}
_RANK = {Relation.SAME: 0, Relation.HYPONYM: 1, Relation.HYPERNYM: 2, Relation.RELATED: 3}


@dataclass(frozen=True)
class LabelRelation:
    """How one word relates to one label.

    sense: the word's WordNet sense (1-based, most frequent first) the relation
    came through; steps: hypernym steps between them (0 for same; for related
    the steps from both to their common ancestor, added).
    """

    label: str
    relation: Relation
    sense: int
    steps: int


@dataclass(frozen=True)
class LabelSpec:
    """What a label denotes in WordNet: its synsets, or (for a phrase WordNet
    lacks, "sports ball") the synsets it is a kind of. Offsets into data.noun."""

    synsets: tuple[int, ...] = ()
    parents: tuple[int, ...] = ()

    @property
    def known(self) -> bool:
        return bool(self.synsets or self.parents)


def open_wordnet(folder: Path) -> WordNet:
    """The process-wide WordNet reader of ``folder``, with the reviewed edges dropped."""
    return WordNet.open(Path(folder), overrides.DROPPED_HYPERNYMS)


def label_spec(wn: WordNet, label: str) -> LabelSpec:
    """The label's synsets: reviewed (:data:`~.label_overrides.LABEL_SYNSETS`), else
    the first concrete sense of the label's phrase, else its last word as a parent."""
    key = overrides.label_key(label)
    if key in overrides.LABEL_SYNSETS or key in overrides.LABEL_PARENTS:
        return LabelSpec(
            tuple(wn.sense(n) for n in overrides.LABEL_SYNSETS.get(key, ())),
            tuple(wn.sense(n) for n in overrides.LABEL_PARENTS.get(key, ())),
        )
    lemma = lemma_key(key)
    for form in base_forms(lemma, wn.index):
        concrete = [s for s in wn.senses(form) if wn.synsets[s].lexname in CONCRETE_LEXNAMES]
        if concrete:
            return LabelSpec((concrete[0],))
    head = lemma.rsplit("_", 1)[-1]
    if head != lemma:
        for form in base_forms(head, wn.index):
            concrete = [s for s in wn.senses(form) if wn.synsets[s].lexname in CONCRETE_LEXNAMES]
            if concrete:
                return LabelSpec(parents=(concrete[0],))
    return LabelSpec()


@functools.cache
def _reviewed(wn: WordNet) -> frozenset[int]:
    """The synsets the reviewed label table names (a traffic light is "communication")."""
    names = [n for names in overrides.LABEL_SYNSETS.values() for n in names]
    names += [n for names in overrides.LABEL_PARENTS.values() for n in names]
    return frozenset(wn.sense(n) for n in names)


def word_senses(wn: WordNet, lemma: str) -> list[tuple[int, int, bool, bool]]:
    """(sense number, offset, may match, counts as evidence) of ``lemma``'s concrete senses.

    A sense may match (same / hyponym) when it is among the first
    :data:`MATCH_SENSES` or the word is the synset's first lemma (its name:
    "mouse" is the computer mouse's, not "machine" the car's). Evidence
    (hypernym / related) comes from the senses that are built-in labels'
    synsets ("bike": motorcycle and bicycle), else from the first concrete
    sense only, so "monitor" (sense 1: a person) brings no Person.
    """
    concrete = [
        (rank, offset)
        for rank, offset in enumerate(wn.senses(lemma), start=1)
        if wn.synsets[offset].lexname in CONCRETE_LEXNAMES or offset in _reviewed(wn)
    ]
    may = {
        offset: rank <= MATCH_SENSES or wn.synsets[offset].lemmas[0] == lemma
        for rank, offset in concrete
    }
    named = {offset for offset in may if offset in _reviewed(wn) and may[offset]}
    out = []
    for rank, offset in concrete:
        may_match = may[offset]
        evidence = offset in named if named else rank == concrete[0][0]
        out.append((rank, offset, may_match, evidence))
    return out


def _label_ancestors(wn: WordNet, spec: LabelSpec) -> dict[int, int]:
    steps: dict[int, int] = {}
    for start, extra in [(s, 0) for s in spec.synsets] + [(p, 1) for p in spec.parents]:
        for node, n in _ancestors_with_edges(wn, start).items():
            if n + extra < steps.get(node, 1 << 30):
                steps[node] = n + extra
    return steps


@functools.cache
def _ancestors_with_edges(wn: WordNet, offset: int) -> dict[int, int]:
    """Ancestors, including the reviewed extra hypernym edges (a mug is a kind of cup)."""
    steps = dict(wn.ancestors(offset))
    for child, parent in _extra_edges(wn):
        if child in steps:
            for node, n in wn.ancestors(parent).items():
                total = steps[child] + 1 + n
                if total < steps.get(node, 1 << 30):
                    steps[node] = total
    return steps


@functools.cache
def _extra_edges_of(wn: WordNet) -> tuple[tuple[int, int], ...]:
    return tuple((wn.sense(c), wn.sense(p)) for c, p in overrides.EXTRA_HYPERNYMS)


def _extra_edges(wn: WordNet) -> tuple[tuple[int, int], ...]:
    return _extra_edges_of(wn)


def relate(
    wn: WordNet,
    lemma: str,
    label: str,
    spec: LabelSpec,
    senses: list[tuple[int, int, bool, bool]] | None = None,
) -> LabelRelation | None:
    """The strongest relation of the word ``lemma`` (a lemma key) to ``label``, or None.

    ``senses``: :func:`word_senses` of ``lemma``, when the caller has them already.
    """
    if not spec.known:
        return None
    forced = overrides.pair_override(lemma, label)
    if forced is not None:
        return LabelRelation(label, Relation(forced), 1, 0) if forced else None
    label_up = _label_ancestors(wn, spec)
    targets = set(spec.synsets) | set(spec.parents)
    best: LabelRelation | None = None
    for rank, offset, may_match, evidence in senses or word_senses(wn, lemma):
        found = None
        if not may_match and not evidence:
            continue
        if may_match and offset in spec.synsets:
            found = LabelRelation(label, Relation.SAME, rank, 0)
        elif may_match and offset in label_up:
            found = LabelRelation(label, Relation.HYPONYM, rank, label_up[offset])
        elif evidence:
            word_up = _ancestors_with_edges(wn, offset)
            above = [word_up[t] for t in targets if t in word_up]
            if above:
                extra = 0 if any(t in word_up for t in spec.synsets) else 1
                found = LabelRelation(label, Relation.HYPERNYM, rank, min(above) + extra)
            else:
                common = [
                    word_up[a] + n
                    for a, n in label_up.items()
                    if a in word_up
                    and word_up[a] <= RELATED_SIDE
                    and n <= RELATED_SIDE
                    and word_up[a] + n <= RELATED_STEPS
                    and wn.depth(a) >= RELATED_MIN_DEPTH
                ]
                if common:
                    found = LabelRelation(label, Relation.RELATED, rank, min(common))
        if found is not None and (best is None or _better(found, best)):
            best = found
    return best


def _better(a: LabelRelation, b: LabelRelation) -> bool:
    return (_RANK[a.relation], a.steps, a.sense) < (_RANK[b.relation], b.steps, b.sense)


# --- the derived table ---------------------------------------------------------------------


def build_table(wordnet_folder: Path, target: Path, labels: Sequence[str] | None = None) -> None:
    """Write ``target`` (JSON): every noun lemma's relations to ``labels`` (the built-ins).

    ``{"format", "labels": [label keys], "words": {lemma: "i:c:sense:steps ..."},
    "known": "lemma\\nlemma..."}`` — ``words`` holds the lemmas with any relation
    (label index i, relation code c), ``known`` the others WordNet has.
    """
    wn = WordNet(wordnet_folder, overrides.DROPPED_HYPERNYMS)
    keys = list(dict.fromkeys(overrides.label_key(x) for x in (labels or overrides.BUILTIN_LABELS)))
    specs = [label_spec(wn, k) for k in keys]
    # Invert the label side, so each lemma is related only to the labels it can reach:
    # at_or_above[a]: labels with a at or above them (same, hyponym);
    # near[a]: labels within RELATED_SIDE below a deep enough a (related);
    # named[t]: labels whose synset or parent is t (hypernym, when t is above the word).
    at_or_above: dict[int, set[int]] = {}
    near: dict[int, set[int]] = {}
    named: dict[int, set[int]] = {}
    for i, spec in enumerate(specs):
        for a, n in _label_ancestors(wn, spec).items():
            at_or_above.setdefault(a, set()).add(i)
            if n <= RELATED_SIDE and wn.depth(a) >= RELATED_MIN_DEPTH:
                near.setdefault(a, set()).add(i)
        for t in spec.synsets + spec.parents:
            named.setdefault(t, set()).add(i)
    forced: dict[str, set[int]] = {}
    for lemma, key in overrides.PAIR_OVERRIDES:
        if key in keys:
            forced.setdefault(lemma, set()).add(keys.index(key))
    words: dict[str, str] = {}
    known: list[str] = []
    lemmas = list(wn.index) + [p for p in IRREGULAR_PLURALS if p not in wn.index]
    for lemma in lemmas:
        source = lemma if lemma in wn.index else IRREGULAR_PLURALS[lemma]
        senses = word_senses(wn, source)
        reach = set(forced.get(source, ()))
        for _, offset, may_match, evidence in senses:
            if may_match:
                reach |= at_or_above.get(offset, set())
            if evidence:
                for a, n in _ancestors_with_edges(wn, offset).items():
                    reach |= named.get(a, set())
                    if n <= RELATED_SIDE:
                        reach |= near.get(a, set())
        entries = []
        for i in sorted(reach):
            found = relate(wn, source, keys[i], specs[i], senses)
            if found is not None:
                entries.append(f"{i}:{_CODE[found.relation]}:{found.sense}:{found.steps}")
        if entries:
            words[lemma] = " ".join(entries)
        else:
            known.append(lemma)
    label_relations = {}
    for key in keys:
        pairs = [
            relate_labels_offline(wn, key, other, spec)
            for other, spec in zip(keys, specs, strict=True)
            if other != key
        ]
        label_relations[key] = " ".join(
            f"{keys.index(f.label)}:{_CODE[f.relation]}:{f.sense}:{f.steps}" for f in pairs if f
        )
    table = {
        "format": TABLE_FORMAT,
        "review": review_digest(),
        "labels": keys,
        "words": words,
        "label_relations": label_relations,
        "known": "\n".join(known),
    }
    target.write_text(json.dumps(table, separators=(",", ":")))


def relate_labels_offline(wn: WordNet, a: str, b: str, spec_b: LabelSpec) -> LabelRelation | None:
    """How label ``a`` relates to label ``b`` (through a's synsets, not a's words)."""
    forced = overrides.pair_override(lemma_key(a), b)
    if forced is not None:
        return LabelRelation(b, Relation(forced), 1, 1) if forced else None
    spec_a = label_spec(wn, a)
    if not spec_a.known or not spec_b.known:
        return None
    if set(spec_a.synsets) & set(spec_b.synsets):
        return LabelRelation(b, Relation.SAME, 1, 0)
    up_b = _label_ancestors(wn, spec_b)
    up_a = _label_ancestors(wn, spec_a)
    if any(s in up_b for s in spec_a.synsets):
        return LabelRelation(
            b, Relation.HYPONYM, 1, min(up_b[s] for s in spec_a.synsets if s in up_b)
        )
    targets = set(spec_b.synsets) | set(spec_b.parents)
    if targets & up_a.keys():
        return LabelRelation(b, Relation.HYPERNYM, 1, min(up_a[t] for t in targets if t in up_a))
    common = [
        up_a[x] + n
        for x, n in up_b.items()
        if x in up_a
        and up_a[x] <= RELATED_SIDE
        and n <= RELATED_SIDE
        and up_a[x] + n <= RELATED_STEPS
        and wn.depth(x) >= RELATED_MIN_DEPTH
    ]
    return LabelRelation(b, Relation.RELATED, 1, min(common)) if common else None


def review_digest() -> str:
    """A fingerprint of what the table is derived from besides WordNet: this module's
    rules and the reviewed label table (their source files), so an edit to either
    makes a pulled table stale rather than silently out of date."""
    digest = hashlib.sha256()
    for module in (__file__, overrides.__file__, wordnet_module.__file__):
        digest.update(Path(module).read_bytes())
    return digest.hexdigest()[:16]


def _parse(entries: str, labels: Sequence[str]) -> list[LabelRelation]:
    out = []
    for entry in entries.split():
        i, code, sense, steps = entry.split(":")
        out.append(LabelRelation(labels[int(i)], _RELATION_OF[code], int(sense), int(steps)))
    return out


class Lexicon:
    """Relations of words to labels: the pulled table, WordNet itself for other labels.

    ``folder`` is the ``wordnet_lexicon`` model folder (``lexicon.json``,
    ``index.noun``, ``data.noun``). Construction is cheap; the table loads on
    first use, WordNet only when a label is not in the table.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self._labels: list[str] | None = None
        self._words: dict[str, str] = {}
        self._label_relations: dict[str, str] = {}
        self._known: set[str] = set()
        self._label_index: set[str] = set()

    def load(self) -> None:
        if self._labels is None:
            table = json.loads((self.folder / TABLE).read_text(encoding="utf-8"))
            if table.get("format") != TABLE_FORMAT:
                raise ValueError(
                    f"{self.folder / TABLE}: expected table format {TABLE_FORMAT}, "
                    f"got {table.get('format')}"
                )
            if table.get("review") != review_digest():
                raise ModelMissingError(
                    f"{self.folder / TABLE} was built from another label review "
                    "(label_overrides.py changed since it was pulled); "
                    "run: vlaskills models pull wordnet_lexicon --force",
                    hints=["run: vlaskills models pull wordnet_lexicon --force"],
                )
            self._words = table["words"]
            self._label_relations = table["label_relations"]
            self._known = set(table["known"].split("\n"))
            self._labels = table["labels"]
            self._label_index = set(table["labels"])

    @property
    def wordnet(self) -> WordNet:
        """WordNet itself, with the reviewed edges dropped (read once per process)."""
        return open_wordnet(self.folder)

    def lemma(self, phrase: str) -> str | None:
        """The WordNet lemma key for a phrase ("Cell phones" → None, "mugs" → "mug"), if any."""
        self.load()
        key = lemma_key(phrase)
        forms = base_forms(key, _Either(self._words, self._known))
        # "shoes" is a lemma of its own (an abstract one): prefer a form that relates to labels
        return next((f for f in forms if f in self._words), forms[0] if forms else None)

    def relations(self, lemma: str, labels: Sequence[str]) -> list[LabelRelation]:
        """The relations of ``lemma`` (from :meth:`lemma`) to each of ``labels`` that has one.

        Labels are given as the detector spells them; results carry that spelling.
        """
        self.load()
        assert self._labels is not None
        by_key: dict[str, list[str]] = {}
        for label in labels:  # a fused vocabulary may spell one label twice ("Cat", "cat")
            by_key.setdefault(overrides.label_key(label), []).append(label)
        out = [
            LabelRelation(label, r.relation, r.sense, r.steps)
            for r in _parse(self._words.get(lemma, ""), self._labels)
            for label in by_key.get(r.label, ())
        ]
        missing = [k for k in by_key if k not in self._label_index]
        if missing:
            wn = self.wordnet
            source = IRREGULAR_PLURALS.get(lemma, lemma) if lemma not in wn.index else lemma
            for key in missing:
                spec = label_spec(wn, key)
                if not spec.known:
                    found = _named_kind(lemma, key)
                else:
                    found = relate(wn, source, key, spec)
                if found is not None:
                    out += [
                        LabelRelation(label, found.relation, found.sense, found.steps)
                        for label in by_key[key]
                    ]
        return out

    def label_relations(self, label: str, labels: Sequence[str]) -> list[LabelRelation]:
        """How ``label`` (a label WordNet has no lemma for, "High heels") relates to ``labels``."""
        out = []
        for other in labels:
            if overrides.label_key(other) == overrides.label_key(label):
                continue
            relation = self.label_relation(label, other)
            if relation is not None:
                out.append(LabelRelation(other, relation, 1, 1))
        return out

    def label_relation(self, a: str, b: str) -> Relation | None:
        """How label ``a`` relates to label ``b`` (same, a kind of it, more general, related)."""
        self.load()
        assert self._labels is not None
        ka, kb = overrides.label_key(a), overrides.label_key(b)
        if ka == kb:
            return Relation.SAME
        if ka in self._label_relations and kb in self._label_index:
            for r in _parse(self._label_relations[ka], self._labels):
                if r.label == kb:
                    return r.relation
            return None
        wn = self.wordnet
        found = relate_labels_offline(wn, ka, kb, label_spec(wn, kb))
        return found.relation if found else None


def _named_kind(lemma: str, key: str) -> LabelRelation | None:
    """For a label WordNet knows nothing of: "red blob" is a kind of "blob" by its last words.

    Only then: WordNet knows "hot dog" and "teddy bear", which are no dog and no bear.
    """
    words, head = lemma_key(key).split("_"), lemma.split("_")
    if len(words) > len(head) and words[-len(head) :] == head:
        return LabelRelation(key, Relation.HYPONYM, 1, 1)
    return None


class _Either:
    """Membership in either of two collections, without building their union."""

    def __init__(self, a: Mapping[str, object], b: set[str]) -> None:
        self._a, self._b = a, b

    def __contains__(self, key: object) -> bool:
        return key in self._a or key in self._b
