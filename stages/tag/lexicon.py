"""Words of a sentence and the lexicon that links ALFRED object classes to the words people use.

The lexicon of a class is the union of: its name split at case changes ("CounterTop" -> "counter
top") and joined ("countertop"), curated synonyms seen in ALFRED's human instructions
("refrigerator" for Fridge, "trash can" for GarbageCan), and WordNet lemmas ("spud" for
Potato). WordNet is noisy for household words ("bar" -> saloon, "toilet" -> "can", "pot",
"bathroom"), so a lemma is taken only from the first noun sense (of the class name or a one-word
synonym) when it names an artifact, food or plant, only when that synset is also the lemma's *own*
first noun sense, and never when it is a curated phrase of another class ("soap" stays SoapBar's).
Sliced pieces ("AppleSliced") use their parent's phrases plus "slice"/"piece" forms ("slice of
apple", "slice of the apple", then "slice of <another sliceable food>", then a bare "slice").
A class's word inside a longer phrase of another class ("toilet" in "toilet paper") is passed over
for a free-standing one; with none, the annotator's whole phrase is the span ("salt shaker" for a
pepper shaker), so one wording gets one span whichever class it stood for.
Matching is on lower-case words with plurals folded. One typo is tolerated where the longer word
has at least ``fuzzy_min_len`` letters and the shorter one letter less ("refridgerators" finds
Fridge, "laddle" Ladle), but never for a sentence word that is itself an English word in WordNet
("close" is not a typo of "closet", "form" not of "fork").
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property, lru_cache

# A word is a run of letters/digits (with an inner apostrophe); any other non-space character is a
# word of its own, so spans index the same list whatever the punctuation.
_WORD_RE = re.compile(r"[A-Za-z0-9]+(?:'[A-Za-z]+)?|[^\sA-Za-z0-9]")


def to_ascii(text: str) -> str:
    """Fold accents and compatibility characters to ASCII; drop what has no ASCII form."""
    return unicodedata.normalize("NFKD", text).encode("ascii", "ignore").decode("ascii")


def words(text: str) -> list[str]:
    """Split ``text`` into the words that spans index (punctuation marks are words too)."""
    return _WORD_RE.findall(to_ascii(text))


def split_camel(name: str) -> list[str]:
    """'CounterTop' -> ['counter', 'top']; 'TVStand' -> ['tv', 'stand']; 'CD' -> ['cd']."""
    parts = re.findall(r"[A-Z]+(?![a-z])|[A-Z]?[a-z]+|[0-9]+", name)
    return [p.lower() for p in parts] or [name.lower()]


# ALFRED's object classes (the types in objectIds and the GotoLocation destinations).
CLASSES = (
    "AlarmClock", "Apple", "AppleSliced", "ArmChair", "BaseballBat", "BasketBall", "Bathtub", "BathtubBasin",
    "Bed", "Book", "Bowl", "Box", "Bread", "BreadSliced", "ButterKnife", "CD", "Cabinet", "Candle", "Cart",
    "CellPhone", "Cloth", "CoffeeMachine", "CoffeeTable", "CounterTop", "CreditCard", "Cup", "Desk",
    "DeskLamp", "DiningTable", "DishSponge", "Drawer", "Dresser", "Egg", "Faucet", "FloorLamp", "Fork",
    "Fridge", "GarbageCan", "Glassbottle", "HandTowel", "HandTowelHolder", "Kettle", "KeyChain", "Knife",
    "Ladle", "Laptop", "Lettuce", "LettuceSliced", "Microwave", "Mug", "Newspaper", "Ottoman", "Pan", "Pen",
    "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "PaperTowelRoll", "Pot", "Potato", "PotatoSliced", "RemoteControl",
    "Safe", "SaltShaker", "Shelf", "SideTable", "Sink", "SinkBasin", "SoapBar", "SoapBottle", "Sofa",
    "Spatula", "Spoon", "SprayBottle", "Statue", "StoveBurner", "TVStand", "TennisRacket", "TissueBox",
    "Toilet", "ToiletPaper", "ToiletPaperHanger", "Tomato", "TomatoSliced", "Towel", "TowelHolder", "Vase",
    "Watch", "WateringCan", "WineBottle",
)

# Synonyms people use in ALFRED's instructions, by class (read off the training instructions).
SYNONYMS: dict[str, tuple[str, ...]] = {
    "AlarmClock": ("alarm clock", "clock", "alarm"),
    "Apple": ("apple", "pear"),
    "ArmChair": ("arm chair", "chair", "recliner", "armchair"),
    "BaseballBat": ("bat", "baseball bat"),
    "BasketBall": ("basketball", "basket ball", "ball"),
    "Bathtub": ("tub", "bathtub", "bath tub", "bath"),
    "BathtubBasin": ("tub", "bathtub", "bath tub", "bath", "basin"),
    "Bed": ("bed", "mattress"),
    "Book": ("book", "textbook", "magazine"),
    "Bowl": ("bowl",),
    "Box": ("box", "cardboard box", "carton", "lunch box"),
    "Bread": ("bread", "loaf", "loaf of bread"),
    "ButterKnife": ("knife", "butter knife"),
    "CD": ("cd", "disc", "disk", "compact disc", "dvd"),
    "Cabinet": ("cabinet", "cupboard", "drawer", "cabinet door"),
    "Candle": ("candle", "candlestick", "candle holder"),
    "Cart": ("cart", "trolley"),
    "CellPhone": ("phone", "cell phone", "cellphone", "mobile phone", "smartphone", "smart phone", "cell"),
    "Cloth": ("cloth", "rag", "washcloth", "wash cloth", "towel"),
    "CoffeeMachine": ("coffee machine", "coffee maker", "coffeemaker", "coffee pot", "espresso machine"),
    "CoffeeTable": ("coffee table", "table"),
    "CounterTop": ("counter", "counter top", "countertop", "counters", "island", "kitchen island", "bar"),
    "CreditCard": ("credit card", "card"),
    "Cup": ("cup", "glass", "goblet"),
    "Desk": ("desk", "table", "desk top", "desktop"),
    "DeskLamp": ("lamp", "desk lamp", "table lamp", "light"),
    "DiningTable": ("table", "dining table", "kitchen table", "dinner table"),
    "DishSponge": ("sponge", "dish sponge"),
    "Drawer": ("drawer", "cabinet"),
    "Dresser": ("dresser", "chest of drawers", "chest", "bureau", "tv stand", "stand", "cabinet", "drawer",
                "table"),
    "Egg": ("egg",),
    "Faucet": ("faucet", "tap", "water"),
    "FloorLamp": ("lamp", "floor lamp", "light"),
    "Fork": ("fork",),
    "Fridge": ("fridge", "refrigerator", "refridgerator", "frig", "freezer", "icebox"),
    "GarbageCan": ("garbage can", "trash can", "trashcan", "garbage", "trash", "bin", "trash bin",
                   "garbage bin", "waste basket", "wastebasket", "recycling bin"),
    "Glassbottle": ("glass bottle", "bottle", "vase", "glass vase"),
    "HandTowel": ("hand towel", "towel"),
    "HandTowelHolder": ("towel holder", "hand towel holder", "towel rack", "towel bar", "towel"),
    "Kettle": ("kettle", "tea kettle", "teakettle", "teapot", "tea pot"),
    "KeyChain": ("keys", "key", "key chain", "keychain", "key ring"),
    "Knife": ("knife", "butcher knife", "kitchen knife"),
    "Ladle": ("ladle", "spoon", "scoop"),
    "Laptop": ("laptop", "computer", "lap top", "notebook", "notebook computer"),
    "Lettuce": ("lettuce", "head of lettuce", "salad", "cabbage"),
    "Microwave": ("microwave", "microwave oven", "oven"),
    "Mug": ("mug", "cup", "coffee mug", "coffee cup"),
    "Newspaper": ("newspaper", "paper", "news paper", "newsletter"),
    "Ottoman": ("ottoman", "foot stool", "footstool", "stool", "foot rest", "bench"),
    "Pan": ("pan", "frying pan", "skillet", "fry pan", "pot"),
    "PaperTowelRoll": ("paper towel roll", "paper towels", "roll of paper towels", "paper towel", "towels", "roll"),
    "Pen": ("pen",),
    "Pencil": ("pencil",),
    "PepperShaker": ("pepper shaker", "pepper", "shaker", "pepper grinder", "grinder"),
    "Pillow": ("pillow", "cushion"),
    "Plate": ("plate", "dish", "saucer", "platter", "tray"),
    "Plunger": ("plunger",),
    "Pot": ("pot", "saucepan", "sauce pan", "pan"),
    "Potato": ("potato",),
    "RemoteControl": ("remote", "remote control", "controller", "control", "tv remote"),
    "Safe": ("safe",),
    "SaltShaker": ("salt shaker", "salt", "shaker", "salt grinder", "grinder"),
    "Shelf": ("shelf", "shelving", "bookshelf", "book shelf", "shelves", "wall shelf", "ledge"),
    "SideTable": ("side table", "table", "end table", "night stand", "nightstand", "stand"),
    "Sink": ("sink", "basin"),
    "SinkBasin": ("sink", "basin", "sink basin", "wash basin"),
    "SoapBar": ("soap", "bar of soap", "soap bar"),
    "SoapBottle": ("soap bottle", "soap", "bottle", "dispenser", "soap dispenser", "soap container", "lotion",
                   "lotion bottle", "bottle of lotion", "bottle of soap", "pump bottle", "soap pump"),
    "Sofa": ("sofa", "couch", "settee"),
    "Spatula": ("spatula", "turner"),
    "Spoon": ("spoon",),
    "SprayBottle": ("spray bottle", "bottle", "spray", "sprayer", "cleaner", "spray container"),
    "Statue": ("statue", "figurine", "sculpture", "statuette", "trophy"),
    "StoveBurner": ("stove", "burner", "stove top", "stovetop", "range", "oven"),
    "TVStand": ("tv stand", "television stand", "stand", "tv table", "media console", "console"),
    "TennisRacket": ("racket", "tennis racket", "racquet", "tennis racquet", "tennis bat"),
    "TissueBox": ("tissue box", "tissues", "box of tissues", "tissue", "box"),
    "Toilet": ("toilet", "commode"),
    "ToiletPaper": ("toilet paper", "roll", "paper", "toilet paper roll", "roll of toilet paper", "tube",
                    "toilet paper tube"),
    "ToiletPaperHanger": ("toilet paper hanger", "toilet paper holder", "toilet paper dispenser", "holder", "hanger",
                          "roll holder"),
    "Tomato": ("tomato",),
    "Towel": ("towel",),
    "TowelHolder": ("towel holder", "towel rack", "towel bar", "rack"),
    "Vase": ("vase", "bottle", "jar"),
    "Watch": ("watch", "wristwatch", "wrist watch"),
    "WateringCan": ("watering can", "can", "water can"),
    "WineBottle": ("wine bottle", "bottle", "wine", "bottle of wine"),
}

SLICEABLE = tuple(c[: -len("Sliced")] for c in CLASSES if c.endswith("Sliced"))
SLICE_WORDS = ("slice", "piece", "wedge", "chunk", "half", "sliced")
SLICE_VERBS = ("slice", "cut")  # slice words that are also imperatives
ARTICLES = ("the", "a", "an")  # "a slice of the apple" is the same phrase as "a slice of apple"
IRREGULAR_PLURALS = {"knives": "knife", "shelves": "shelf", "loaves": "loaf", "halves": "half",
                     "potatoes": "potato", "tomatoes": "tomato", "boxes": "box", "dishes": "dish",
                     "glasses": "glass", "benches": "bench", "couches": "couch"}


def fold(word: str) -> str:
    """Lower-case and fold plurals so 'Knives' and 'knife' compare equal."""
    w = word.lower()
    if w in IRREGULAR_PLURALS:
        return IRREGULAR_PLURALS[w]
    if len(w) > 3 and w.endswith("s") and not w.endswith(("ss", "us", "is")):
        return w[:-1]
    return w


def _within_one_edit(a: str, b: str) -> bool:
    """True if ``a`` becomes ``b`` by one insertion, deletion, substitution or adjacent swap."""
    if a == b:
        return True
    la, lb = len(a), len(b)
    if abs(la - lb) > 1:
        return False
    if la == lb:
        diff = [i for i in range(la) if a[i] != b[i]]
        if len(diff) == 1:
            return True
        return len(diff) == 2 and diff[1] == diff[0] + 1 and a[diff[0]] == b[diff[1]] and a[diff[1]] == b[diff[0]]
    if la > lb:
        a, b = b, a
    for i in range(len(b)):
        if b[:i] + b[i + 1:] == a:
            return True
    return False


def word_matches(token: str, lex_word: str, fuzzy_min_len: int = 6) -> bool:
    """Does a sentence token match a lexicon word (plural-folded; one typo allowed in long words)?"""
    return _folded_match(fold(token), lex_word, fuzzy_min_len)


@lru_cache(maxsize=200_000)
def _folded_match(t: str, lex_word: str, fuzzy_min_len: int) -> bool:
    if t == lex_word:
        return True
    if max(len(t), len(lex_word)) < fuzzy_min_len or min(len(t), len(lex_word)) < fuzzy_min_len - 1:
        return False
    return _within_one_edit(t, lex_word) and not is_english_word(t)


@lru_cache(maxsize=100_000)
def is_english_word(word: str) -> bool:
    """Is ``word`` (folded) a word WordNet knows in any part of speech? Such words are never typos."""
    wn = _wordnet()
    return wn is not None and bool(wn.synsets(word))


@lru_cache(maxsize=1)
def _wordnet():
    """NLTK's WordNet reader, or None where the corpus is not installed (the lexicon still works)."""
    try:
        from nltk.corpus import wordnet as wn

        wn.ensure_loaded()
        return wn
    except (LookupError, OSError, ImportError):
        return None


# WordNet senses that can name a household object; others ("range" as scope, "tap" as a sound)
# would put milestones on words like "reach" or "pat".
OBJECT_LEXNAMES = ("noun.artifact", "noun.food", "noun.plant")


def wordnet_lemmas(phrase: str) -> list[str]:
    """Lemmas of the first noun sense of ``phrase`` when it names a physical object or food, keeping
    only lemmas whose own first noun sense is that synset ("can" is first a tin, not a toilet)."""
    wn = _wordnet()
    if wn is None:
        return []
    synsets = wn.synsets(phrase.replace(" ", "_"), pos="n")
    if not synsets or synsets[0].lexname() not in OBJECT_LEXNAMES:
        return []
    syn = synsets[0]
    out = []
    for lem in syn.lemmas():
        senses = wn.synsets(lem.name(), pos="n")
        if senses and senses[0] == syn:
            out.append(lem.name().replace("_", " ").lower())
    return out


@dataclass(frozen=True)
class Lexicon:
    """Class name -> phrases (tuples of folded words) in priority order; built once per label run."""

    phrases: dict[str, tuple[tuple[str, ...], ...]] = field(default_factory=dict)
    fuzzy_min_len: int = 6

    def lookup(self, cls: str) -> tuple[tuple[str, ...], ...]:
        """Phrases for ``cls`` (any case, e.g. 'sinkbasin' or 'SinkBasin'); unknown classes by their split name."""
        key = self._key(cls)
        if key in self.phrases:
            return self.phrases[key]
        return _phrases_for(key, use_wordnet=False)

    @cached_property
    def _keys(self) -> dict[str, str]:
        """Lower-case class name -> its spelling here (what :func:`canonical_class` finds, as a dict)."""
        out: dict[str, str] = {}
        for k in self.phrases:
            out.setdefault(k.lower(), k)
        return out

    def _key(self, cls: str) -> str:
        return self._keys.get(cls.lower(), cls)

    def find(self, tokens: Sequence[str], cls: str, taken: Iterable[int] = ()) -> tuple[int, int] | None:
        """Where ``cls`` is named in ``tokens``, avoiding the word indices in ``taken``.

        Phrases are tried in priority order (the class's own name, then synonyms, then WordNet
        lemmas); the first occurrence of the first phrase found wins, grown to the longest phrase
        of the class that covers it ("butter knife", not "knife"). An occurrence inside a longer
        phrase of another class ("toilet" in "toilet paper") is passed over for a free-standing
        one; where there is none, the first such occurrence is taken grown over that whole phrase
        (the words the annotator used: "salt shaker" for a pepper shaker, "frying pan" for a pot).
        Returns (start, end), end exclusive.
        """
        blocked = set(taken)
        key = self._key(cls)
        phrases = self.lookup(cls)
        folded = [fold(t) for t in tokens]
        fz = self.fuzzy_min_len

        def at(i: int, phrase: tuple[str, ...]) -> bool:
            n = len(phrase)
            if i < 0 or i + n > len(folded):
                return False
            for k in range(n):
                if i + k in blocked or not _folded_match(folded[i + k], phrase[k], fz):
                    return False
            return True

        embedded: tuple[int, int] | None = None
        for phrase in phrases:
            for i in range(len(folded) - len(phrase) + 1):
                if not at(i, phrase):
                    continue
                # Grow to the longest phrase of the class that covers this match, on either
                # side: "tennis racquet" rather than "racquet", "butter knife" not "knife".
                best = (i, i + len(phrase))
                for p in phrases:
                    for k in range(i + len(phrase) - len(p), i + 1):
                        if len(p) > best[1] - best[0] and at(k, p):
                            best = (k, k + len(p))
                cover = best
                for q, j, owner in self._containing(phrase):
                    k = i - j
                    # "Slice tomato on the table" is a verb and its object, not the piece "slice tomato".
                    verb = j > 0 and q[0] in SLICE_VERBS and q[1] != "of"
                    if owner != key and not verb and len(q) > cover[1] - cover[0] and at(k, q):
                        cover = (k, k + len(q))
                if cover == best:
                    return best
                if embedded is None:
                    embedded = cover
        return embedded

    @cached_property
    def _by_word(self) -> dict[str, list[tuple[tuple[str, ...], int, str]]]:
        """Lexicon word -> every (phrase, position of the word in it, class) of the whole lexicon."""
        out: dict[str, list[tuple[tuple[str, ...], int, str]]] = {}
        for c, phrases in self.phrases.items():
            for q in phrases:
                for j, w in enumerate(q):
                    out.setdefault(w, []).append((q, j, c))
        return out

    def _containing(self, phrase: tuple[str, ...]) -> list[tuple[tuple[str, ...], int, str]]:
        """(longer phrase, offset, class) of every lexicon phrase that contains ``phrase``."""
        n = len(phrase)
        return [(q, j, c) for q, j, c in self._by_word.get(phrase[0], ())
                if len(q) > n and q[j:j + n] == phrase]


def canonical_class(cls: str, known: Iterable[str]) -> str:
    """Map 'sinkbasin' / 'SinkBasin' / 'SINKBASIN' onto the known class spelling."""
    low = cls.lower()
    for k in known:
        if k.lower() == low:
            return k
    return cls


def _ordered(items: Iterable[tuple[str, ...]]) -> tuple[tuple[str, ...], ...]:
    return tuple(dict.fromkeys(p for p in items if p))


def _phrases_for(cls: str, use_wordnet: bool) -> tuple[tuple[str, ...], ...]:
    """The phrases naming ``cls``, in priority order (see :meth:`Lexicon.find`)."""
    base = cls[: -len("Sliced")] if cls.endswith("Sliced") and len(cls) > len("Sliced") else None
    if base is not None:
        parent = _phrases_for(base, use_wordnet)
        combos = [q for p in parent for s in SLICE_WORDS
                  for q in ((s, "of", *p), *((s, "of", a, *p) for a in ARTICLES), (*p, s), (s, *p))]
        # "a slice of potato" for a tomato slice: the annotator's whole phrase, not just "slice".
        others = [(s, "of", *a, *_fold_phrase(" ".join(split_camel(o)))) for o in SLICEABLE if o != base
                  for s in SLICE_WORDS for a in ((), *((x,) for x in ARTICLES))]
        return _ordered([*combos, *parent, *others, *((s,) for s in SLICE_WORDS if s != "sliced")])
    split = split_camel(cls)
    curated = [" ".join(split), "".join(split), *SYNONYMS.get(cls, ())]
    lemmas: list[str] = []
    if use_wordnet:
        # Lemmas of the name's first noun synset, then of each one-word synonym's (lowest priority).
        lemmas += wordnet_lemmas("".join(split))
        if len(split) > 1:
            lemmas += wordnet_lemmas(" ".join(split))
        for syn in SYNONYMS.get(cls, ()):
            if " " not in syn:
                lemmas += wordnet_lemmas(syn)
    owners = _curated_owners()
    lemma_phrases = [_fold_phrase(p) for p in lemmas if p.strip()]
    lemma_phrases = [p for p in lemma_phrases if owners.get(p, {cls}) <= {cls}]
    return _ordered([*(_fold_phrase(p) for p in curated if p.strip()), *lemma_phrases])


def _fold_phrase(phrase: str) -> tuple[str, ...]:
    return tuple(fold(w) for w in phrase.split())


@lru_cache(maxsize=1)
def _curated_owners() -> dict[tuple[str, ...], set[str]]:
    """Folded curated phrase (class-name splits and synonyms) -> the classes it names."""
    out: dict[tuple[str, ...], set[str]] = {}
    for cls in set(CLASSES) | set(SYNONYMS):
        split = split_camel(cls)
        for p in (" ".join(split), "".join(split), *SYNONYMS.get(cls, ())):
            out.setdefault(_fold_phrase(p), set()).add(cls)
    return out


def build_lexicon(classes: Iterable[str] = (), use_wordnet: bool = True, fuzzy_min_len: int = 6) -> Lexicon:
    """The lexicon over ALFRED's classes plus any extra ``classes`` (e.g. a generated world's)."""
    names = set(classes) | set(CLASSES) | set(SYNONYMS)
    return Lexicon({c: _phrases_for(c, use_wordnet) for c in sorted(names)}, fuzzy_min_len)
