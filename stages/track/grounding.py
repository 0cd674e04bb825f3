"""Ground milestone target phrases to ALFRED class labels with WordNet Wu-Palmer similarity.

The paper matches target names from the instruction ("kitchen island") to detector labels
("CounterTop") with NLTK's WUP similarity over WordNet 3.0 and keeps the best label above a
threshold. A label such as ``SinkBasin`` is first split into words; its WordNet forms are the
compound (``sink_basin``), the concatenation (``sinkbasin``) and the head word, whichever
WordNet knows, plus a short lexicon for labels whose head word misleads (``SoapBar`` is soap,
not a bar). The head word also stands for a compound WordNet files under it (a floor lamp is
a lamp, a butter knife a knife; a garbage can is no tin can), so "lamp" grounds to FloorLamp.
Only senses that are physical entities count, so "cd" does not match a candle through the
candela unit.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

# Labels whose automatic WordNet forms miss what people call them, or whose head word is a
# different thing (CounterTop's head "top", SoapBar's "bar", CoffeeMachine's "machine").
# Each entry replaces the head-word form; the compound and concatenation forms still apply.
LEXICON: dict[str, tuple[str, ...]] = {
    "CounterTop": ("countertop", "counter", "kitchen_island"),
    "SinkBasin": ("sink", "basin"),
    "Sink": ("sink",),
    "BathtubBasin": ("bathtub", "tub"),
    "StoveBurner": ("stove", "burner"),
    "StoveKnob": ("knob",),
    "SoapBar": ("soap",),
    "SoapBottle": ("soap", "bottle"),
    "CoffeeMachine": ("coffee_maker",),
    "TVStand": ("stand", "television_stand"),
    "SideTable": ("table", "nightstand", "end_table"),
    "DishSponge": ("sponge",),
    "SprayBottle": ("spray", "bottle"),
    "Glassbottle": ("bottle",),
    "DeskLamp": ("lamp",),
    "KeyChain": ("key", "key_ring"),
    "LightSwitch": ("switch",),
    "TissueBox": ("tissue", "box"),
    "LaundryHamper": ("hamper",),
    "LaundryHamperLid": ("lid",),
    "PaperTowelRoll": ("paper_towel",),
    "ToiletPaperHanger": ("toilet_roll_holder", "holder"),
    "HandTowelHolder": ("towel_rack", "holder"),
    "TowelHolder": ("towel_rack", "holder"),
    "CellPhone": ("cellphone",),
    "CD": ("compact_disk",),
    "Boots": ("boot",),
    "Blinds": ("blind",),
    "Curtains": ("curtain",),
    "Television": ("television", "tv"),
    "Fridge": ("fridge",),
    "ArmChair": ("armchair",),
    # Read off misses on the *training* split's step sentences ("turn on the water").
    "Faucet": ("faucet", "water"),
    "Cup": ("cup", "glass"),
    "Cabinet": ("cabinet", "cupboard"),
    "Microwave": ("microwave", "oven"),
    "GarbageCan": ("garbage_can", "wastebasket"),
    # Read off misses on valid_seen: ALFRED's Cloth is a washcloth, which people call a rag.
    "Cloth": ("cloth", "washcloth", "rag"),
}

_CAMEL = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")
_STOP = {"the", "a", "an", "of", "to", "on", "in", "and", "with", "from", "that", "this", "its", "it"}
# Head nouns naming a part of the thing ("apple slice", "half of the bread"): the thing decides.
_PARTITIVE = {"slice", "slices", "sliced", "piece", "pieces", "half", "halves", "wedge", "wedges", "chunk", "chunks", "bit", "part"}


def split_label(label: str) -> list[str]:
    """``CounterTop`` -> ``["counter", "top"]``; ``TVStand`` -> ``["tv", "stand"]``; sliced pieces keep their base."""
    base = label[: -len("Sliced")] if label.endswith("Sliced") else label
    return [w.lower() for w in _CAMEL.findall(base)]


@dataclass(frozen=True)
class Grounding:
    """The best label for a target, its similarity, and whether it clears the threshold."""

    target: str
    label: str | None
    score: float


@functools.lru_cache(maxsize=1)
def english_wordnet():
    """WordNet 3.0 from NLTK_DATA, English only: nltk's stock reader also maps every sense key for
    the multilingual OMW (reading index.sense twice), which costs seconds per process and is unused."""
    import warnings

    import nltk.data
    from nltk.corpus.reader.wordnet import WordNetCorpusReader

    class _EnglishWordNet(WordNetCorpusReader):
        def map_wn(self, version="wordnet"):
            return None

    try:
        root = nltk.data.find("corpora/wordnet")
    except LookupError as exc:  # nltk's message lists the directories it searched
        raise RuntimeError(f"WordNet 3.0 is not installed for nltk (set NLTK_DATA): {exc}") from exc
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "multilingual functions are not available": as intended
        return _EnglishWordNet(root, None)


class Grounder:
    """WUP grounding of target phrases to class labels, cached per (phrase, label)."""

    def __init__(self, threshold: float = 0.85):
        self.threshold = threshold
        wn = english_wordnet()
        self._wn = wn
        self._physical = wn.synset("physical_entity.n.01")
        self._sim = functools.lru_cache(maxsize=None)(self._similarity_uncached)
        self._synsets = functools.lru_cache(maxsize=None)(self._synsets_uncached)
        self._form_similarity = functools.lru_cache(maxsize=None)(self._form_similarity_uncached)

    # --- WordNet forms ----------------------------------------------------------------
    def _synsets_uncached(self, form: str) -> tuple:
        """Noun senses of ``form`` that are physical entities (morphy handles plurals)."""
        wn = self._wn
        out = []
        for s in wn.synsets(form, pos=wn.NOUN):
            if self._physical in s.common_hypernyms(self._physical):
                out.append(s)
        return tuple(out)

    def label_forms(self, label: str) -> list[str]:
        """The WordNet forms standing for ``label``: compound, concatenation, head (or lexicon)."""
        words = split_label(label)
        forms = ["_".join(words), "".join(words)]
        base = label[: -len("Sliced")] if label.endswith("Sliced") else label
        if base in LEXICON:
            forms += list(LEXICON[base])
        elif words and not any(self._synsets(f) for f in forms):
            # The head word only when WordNet lacks the compound: GarbageCan is not any "can".
            forms.append(words[-1])
        if len(words) > 1 and self._kind_of(forms[:2], words[-1]):
            # A floor lamp is a lamp, a butter knife a knife: people name such things by their
            # head word, so "lamp" grounds to FloorLamp as fully as to a Lamp.
            forms.append(words[-1])
        seen: dict[str, None] = {}
        for f in forms:
            if f and self._synsets(f):
                seen.setdefault(f, None)
        return list(seen)

    def _kind_of(self, forms: Sequence[str], head: str) -> bool:
        """Does WordNet file a sense of one of ``forms`` under a sense of ``head`` (is-a)?"""
        heads = set(self._synsets(head))
        if not heads:
            return False
        for f in forms:
            for s in self._synsets(f):
                if heads & set(s.closure(lambda x: x.hypernyms() + x.instance_hypernyms())):
                    return True
        return False

    def _words(self, target: str) -> list[str]:
        words = [w for w in re.findall(r"[a-z]+", target.lower()) if w not in _STOP]
        kept = [w for w in words if w not in _PARTITIVE]
        return kept or words

    def target_forms(self, target: str) -> list[str]:
        """Forms of a target phrase: the whole phrase as a compound, then its head noun, then other words."""
        words = self._words(target)
        if not words:
            return []
        for n in range(len(words), 1, -1):
            # A compound WordNet knows ("trash can") is the whole meaning: its head alone ("can")
            # would also match a toilet.
            for f in ("_".join(words[-n:]), "".join(words[-n:])):
                if self._synsets(f):
                    return [f]
        forms = [words[-1], *reversed(words[:-1])]
        seen: dict[str, None] = {}
        for f in forms:
            if self._synsets(f):
                seen.setdefault(f, None)
            elif "_" not in f:
                # A closed compound WordNet lacks ("nightstand"): judge it by its head ("stand").
                for i in range(len(f) - 3, 2, -1):
                    if self._wn.synsets(f[:i]) and self._synsets(f[i:]):
                        seen.setdefault(f[i:], None)
                        break
        return list(seen)

    # --- similarity -------------------------------------------------------------------
    def _similarity_uncached(self, target: str, label: str) -> float:
        words = self._words(target)
        lwords = split_label(label)
        n = len(lwords)
        if lwords and any(words[i : i + n] == lwords for i in range(len(words) - n + 1)):
            return 1.0  # the phrase names the label outright ("coffee machine", "toilet paper roll")
        tforms = self.target_forms(target)
        lforms = self.label_forms(label)
        if not tforms or not lforms:
            return 0.0
        # The phrase's most specific known form decides: "desk lamp" is judged as a lamp only
        # when WordNet has no "desk_lamp"; modifiers are a last resort (discounted).
        best = 0.0
        head = words[-1] if words else ""
        for tf in tforms:
            discount = 1.0 if (tf.endswith(head) or "_" in tf) else 0.9
            for lf in lforms:
                best = max(best, discount * self._form_similarity(tf, lf))
        return best

    def _form_similarity_uncached(self, a: str, b: str) -> float:
        if a == b:
            return 1.0
        best = 0.0
        for sa in self._synsets(a):
            for sb in self._synsets(b):
                s = sa.wup_similarity(sb) or 0.0
                if s > best:
                    best = s
        return best

    def similarity(self, target: str, label: str) -> float:
        """WUP similarity in [0, 1] between a target phrase and a class label."""
        return self._sim(target.strip().lower(), label)

    def _overlap(self, target: str, label: str) -> tuple[int, int, int, int]:
        """Tie-breaks among equally similar labels: a piece of something ("slice of bread") is the
        Sliced class and a whole thing is not; then a label the phrase names outright ("cabinet
        door" is a Cabinet); then more shared words; then the more specific
        (longer) class name, so "sink" is the SinkBasin one puts things in rather than the Sink."""
        all_words = re.findall(r"[a-z]+", target.lower())
        tw = set(all_words)
        lw = split_label(label)
        if not lw:
            return (0, 0, 0)
        piece = any(w in _PARTITIVE or w.startswith("slice") for w in all_words)
        sliced_ok = int(piece == label.endswith("Sliced"))
        base = label[: -len("Sliced")] if label.endswith("Sliced") else label
        names = {"_".join(lw), "".join(lw), *LEXICON.get(base, ())}
        grams = {sep.join(all_words[i:j]) for sep in ("_", "") for i in range(len(all_words))
                 for j in range(i + 1, len(all_words) + 1)}
        named = int(bool(names & grams))
        shared = sum(w in tw for w in lw) + (len(lw) if len(lw) > 1 and "".join(lw) in tw else 0)
        return (sliced_ok, named, shared, len(lw))

    def rank(self, target: str, labels: Iterable[str]) -> list[tuple[str, float]]:
        """Labels by similarity to ``target``, best first (ties broken by shared words, then name)."""
        uniq = sorted(set(labels))
        scored = [(lab, self.similarity(target, lab), self._overlap(target, lab)) for lab in uniq]
        scored.sort(key=lambda x: (-x[1], *(-v for v in x[2]), x[0]))
        return [(lab, s) for lab, s, _ in scored]

    def ground_all(self, target: str, labels: Iterable[str]) -> set[str]:
        """Every label that ties for the best similarity (above the threshold): "box" is a Box or
        a TissueBox, "sink" a Sink or a SinkBasin. The checker accepts any of them, as the paper's
        "reachable object whose label has the highest similarity" does when several share it."""
        uniq = sorted(set(labels))
        if not uniq:
            return set()
        scored = [(lab, self.similarity(target, lab), self._overlap(target, lab)[0]) for lab in uniq]
        best = max((s, sl) for _, s, sl in scored)
        if best[0] < self.threshold:
            return set()
        return {lab for lab, s, sl in scored if (s, sl) == best}

    def ground(self, target: str, labels: Sequence[str] | Iterable[str]) -> Grounding:
        """The best label for ``target`` among ``labels``, or ``label=None`` below the threshold."""
        ranked = self.rank(target, labels)
        if not ranked or ranked[0][1] < self.threshold:
            return Grounding(target, None, ranked[0][1] if ranked else 0.0)
        return Grounding(target, ranked[0][0], ranked[0][1])
