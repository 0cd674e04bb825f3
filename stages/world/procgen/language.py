"""Annotations in the way ALFRED's annotators write them: a goal and one sentence per subgoal.

Each annotator has a style (terse or wordy, careful or sloppy punctuation, how much of the path
it describes) and its own words for things: real English synonyms and paraphrases of the class
names (fridge / refrigerator, counter / countertop / kitchen island, couch / sofa), so that the
tagger's lexicon and WordNet grounding meet words that are not the class name. Navigation
sentences follow the planned path: the turns and walks it actually takes.
"""

from __future__ import annotations

import random
import re
from typing import Any

from stages.world.objects import type_info

_ARTICLE = re.compile(r"\b([Aa]) ([aeiou])")  # "a apple" -> "an apple"

NAMES: dict[str, tuple[str, ...]] = {
    "Fridge": ("fridge", "refrigerator", "fridge", "icebox"),
    "CounterTop": ("counter", "countertop", "kitchen counter", "counter top", "kitchen island"),
    "SinkBasin": ("sink", "sink basin", "basin", "kitchen sink"),
    "Sink": ("sink",),
    "Microwave": ("microwave", "microwave oven", "microwave"),
    "DiningTable": ("table", "dining table", "kitchen table", "dinner table"),
    "CoffeeTable": ("coffee table", "table", "low table", "cocktail table"),
    "SideTable": ("side table", "end table", "nightstand", "small table", "stand"),
    "Sofa": ("sofa", "couch", "couch", "settee"),
    "ArmChair": ("armchair", "chair", "arm chair", "easy chair"),
    "Bed": ("bed", "bed", "mattress"),
    "Desk": ("desk", "desk", "writing desk", "table"),
    "Dresser": ("dresser", "chest of drawers", "bureau", "dresser"),
    "Shelf": ("shelf", "wall shelf", "ledge", "shelf"),
    "Drawer": ("drawer", "drawer", "top drawer"),
    "Cabinet": ("cabinet", "cupboard", "cabinet", "wall cabinet"),
    "GarbageCan": ("garbage can", "trash can", "bin", "wastebasket", "trash bin", "garbage"),
    "Toilet": ("toilet", "toilet", "commode", "toilet tank"),
    "ToiletPaperHanger": ("toilet paper holder", "toilet paper hanger", "roll holder"),
    "HandTowelHolder": ("towel holder", "towel rack", "towel bar"),
    "Cart": ("cart", "trolley", "rolling cart"),
    "StoveBurner": ("stove", "burner", "stove top", "stovetop", "range"),
    "CoffeeMachine": ("coffee maker", "coffee machine", "coffeemaker"),
    "TVStand": ("tv stand", "television stand", "media console", "stand"),
    "Ottoman": ("ottoman", "footstool", "pouf"),
    "DeskLamp": ("lamp", "desk lamp", "table lamp", "light"),
    "FloorLamp": ("floor lamp", "lamp", "standing lamp", "light"),
    "Apple": ("apple",), "Tomato": ("tomato",), "Potato": ("potato", "spud", "potato"),
    "Lettuce": ("lettuce", "head of lettuce", "lettuce"), "Bread": ("bread", "loaf of bread", "loaf"),
    "Egg": ("egg",), "Mug": ("mug", "coffee mug", "cup", "mug"), "Cup": ("cup", "glass", "cup"),
    "Bowl": ("bowl",), "Plate": ("plate", "dish", "plate"), "Pan": ("pan", "frying pan", "skillet"),
    "Pot": ("pot", "saucepan", "pot"), "Kettle": ("kettle", "tea kettle", "teapot"),
    "Knife": ("knife", "kitchen knife", "butcher knife"), "ButterKnife": ("butter knife", "knife"),
    "Fork": ("fork",), "Spoon": ("spoon",), "Spatula": ("spatula", "turner", "spatula"), "Ladle": ("ladle",),
    "SaltShaker": ("salt shaker", "salt"), "PepperShaker": ("pepper shaker", "pepper"),
    "DishSponge": ("sponge", "dish sponge"), "WineBottle": ("wine bottle", "bottle", "bottle of wine"),
    "SoapBottle": ("soap bottle", "soap dispenser", "bottle of soap"),
    "PaperTowelRoll": ("paper towel roll", "paper towels", "roll of paper towels"),
    "RemoteControl": ("remote", "remote control", "controller", "remote"),
    "KeyChain": ("keys", "key chain", "keychain", "key ring"), "CreditCard": ("credit card", "card"),
    "Watch": ("watch", "wristwatch"), "Newspaper": ("newspaper", "paper", "newspaper"),
    "Statue": ("statue", "figurine", "sculpture", "statuette"), "Vase": ("vase",),
    "Box": ("box", "cardboard box", "carton"), "Laptop": ("laptop", "computer", "notebook computer"),
    "Pillow": ("pillow", "cushion", "pillow"), "CellPhone": ("phone", "cell phone", "cellphone", "mobile phone"),
    "TissueBox": ("tissue box", "box of tissues", "tissues"), "Candle": ("candle",),
    "WateringCan": ("watering can",), "AlarmClock": ("alarm clock", "clock", "alarm clock"),
    "Book": ("book",), "CD": ("cd", "disc", "compact disc"), "Pen": ("pen",), "Pencil": ("pencil",),
    "TennisRacket": ("tennis racket", "racket", "racquet"), "BaseballBat": ("baseball bat", "bat"),
    "BasketBall": ("basketball", "ball"), "TeddyBear": ("teddy bear", "stuffed bear", "bear"),
    "Cloth": ("cloth", "rag", "washcloth"), "ToiletPaper": ("toilet paper", "roll of toilet paper", "toilet roll"),
    "SprayBottle": ("spray bottle", "sprayer", "bottle of cleaner"), "SoapBar": ("soap", "bar of soap", "soap bar"),
    "HandTowel": ("hand towel", "towel"), "ScrubBrush": ("scrub brush", "brush"),
}
# Things an annotator describes by colour or size ("the yellow apple"), not furniture.
_SMALL = {t for t in NAMES if type_info(t, warn=False).pickupable}
INSIDE = {"Fridge", "Microwave", "SinkBasin", "Cabinet", "Drawer", "GarbageCan", "Box", "Bowl", "Pot", "Cup",
          "Mug", "Pan", "CoffeeMachine"}
ADJ = ("small", "large", "white", "black", "red", "yellow", "brown", "grey", "blue", "green", "round", "tall")
_PLURAL = {"tomato": "tomatoes", "potato": "potatoes", "knife": "knives", "butter knife": "butter knives",
           "box": "boxes", "watch": "watches", "glass": "glasses", "keys": "sets of keys", "dish": "dishes",
           "loaf": "loaves", "brush": "brushes", "scrub brush": "scrub brushes", "tissues": "boxes of tissues",
           "paper towels": "rolls of paper towels", "pepper": "pepper shakers", "salt": "salt shakers",
           "soap": "bars of soap", "lettuce": "heads of lettuce", "bread": "loaves of bread"}


def plural(word: str) -> str:
    if word in _PLURAL:
        return _PLURAL[word]
    if " of " in word:
        head, tail = word.split(" of ", 1)
        return f"{plural(head)} of {tail}"
    return word + ("es" if word.endswith(("s", "sh", "ch", "x")) else "s")


class Annotator:
    """One annotator's habits: vocabulary, verbosity and punctuation."""

    def __init__(self, rng: random.Random):
        self.rng = rng
        self.verbose = rng.random()  # 0 terse .. 1 wordy
        self.path_detail = rng.random() < 0.55  # describes turns and walks
        self.lower = rng.random() < 0.35  # writes in lower case without full stops
        self.words: dict[str, str] = {}

    def name(self, otype: str, sliced: bool = False) -> str:
        if otype not in self.words:
            opts = NAMES.get(otype, (otype.lower(),))
            self.words[otype] = self.rng.choice(opts)
        w = self.words[otype]
        if self.rng.random() < 0.15:  # the same annotator sometimes varies the word
            w = self.rng.choice(NAMES.get(otype, (w,)))
        if sliced:
            w = self.rng.choice((f"slice of {w}", f"{w} slice", f"sliced {w}", f"piece of {w}"))
        elif otype in _SMALL and self.rng.random() < 0.12 * self.verbose and " " not in w:
            w = f"{self.rng.choice(ADJ)} {w}"
        return w

    def finish(self, s: str) -> str:
        s = _ARTICLE.sub(lambda m: m.group(1) + "n " + m.group(2), s.strip())
        if self.lower:
            return s[0].lower() + s[1:].rstrip(".")
        s = s[0].upper() + s[1:]
        return s if s.endswith((".", "!")) else s + "."

    def pick(self, *options: str) -> str:
        return self.rng.choice(options)


def prep(otype: str) -> str:
    return "in" if otype in INSIDE else "on"


def _runs(acts: list[str]) -> list[tuple[str, Any]]:
    """Compress a nav sequence into [("turn", "left"|"right"|"around"), ("walk", n), ...]."""
    out: list[tuple[str, Any]] = []
    for a in acts:
        if a == "MoveAhead":
            if out and out[-1][0] == "walk":
                out[-1] = ("walk", out[-1][1] + 1)
            else:
                out.append(("walk", 1))
        else:
            d = "left" if a == "RotateLeft" else "right"
            if out and out[-1][0] == "turn" and out[-1][1] in ("left", "right"):
                prev = out[-1][1]
                out[-1] = ("turn", "around") if prev == d else ("turn", "none")
            else:
                out.append(("turn", d))
    return [r for r in out if r != ("turn", "none")]


def _walk(an: Annotator, n: int) -> str:
    if n <= 1:
        return an.pick("take a step forward", "step forward", "move forward a bit")
    if n <= 3:
        return an.pick("walk forward", "take a few steps", "go forward", "move ahead a little")
    if n >= 10:
        return an.pick("walk across the room", "go all the way across the room", "walk straight ahead")
    return an.pick("walk forward", "go straight", "walk ahead", "keep going straight", "head forward")


def _turn(an: Annotator, d: str) -> str:
    if d == "around":
        return an.pick("turn around", "turn around", "about face", "spin around")
    return an.pick(f"turn {d}", f"turn to the {d}", f"turn {d}", f"go {d}", f"hang a {d}")


def relation(an: Annotator, near: tuple[str, str]) -> str:
    """ "to the left of the fridge" for a landmark the target is left of (as the agent sees it)."""
    n = an.name(near[0])
    return {"left": an.pick(f"to the left of the {n}", f"left of the {n}"),
            "right": an.pick(f"to the right of the {n}", f"right of the {n}"),
            "next": an.pick(f"next to the {n}", f"by the {n}", f"beside the {n}", f"near the {n}")}[near[1]]


def goto_sentence(an: Annotator, acts: list[str], target: str, near: tuple[str, str] | None = None) -> str:
    """A step sentence for one GotoLocation subgoal, following the path's turns and walks."""
    runs = _runs(acts)
    dest = an.pick(f"the {target}", f"the {target}", f"the {target} ahead")
    if near is not None and an.rng.random() < 0.15 + 0.5 * an.verbose:
        dest = f"the {target} {relation(an, near)}"
    if not runs:
        return an.finish(an.pick(f"face the {target}", f"look at the {target}", f"stay at the {target}"))
    if an.verbose < 0.2 and an.rng.random() < 0.6:
        # terse or under-specified: the destination only, or just the first move
        first = runs[0]
        if first[0] == "turn" and an.rng.random() < 0.4:
            return an.finish(_turn(an, first[1]))
        return an.finish(an.pick(f"go to the {target}", f"{target}", f"to the {target}", f"walk to the {target}"))
    if not an.path_detail or len(runs) > 6:
        lead = ""
        if runs[0][0] == "turn" and an.rng.random() < 0.7:
            lead = _turn(an, runs[0][1]) + an.pick(" and ", ", then ", " and ")
        return an.finish(lead + an.pick(f"go to {dest}", f"walk to {dest}", f"head over to {dest}",
                                        f"move to {dest}", f"walk over to {dest}"))
    parts = [(_turn(an, r[1]) if r[0] == "turn" else _walk(an, r[1])) for r in runs]
    if runs[-1][0] == "walk":
        parts[-1] = an.pick(f"{parts[-1]} to {dest}", f"{parts[-1]} until you reach {dest}",
                            f"{parts[-1]} to {dest}")
    else:
        parts[-1] = an.pick(f"{parts[-1]} to face {dest}", f"{parts[-1]} towards {dest}")
    seps = [an.pick(", then ", " and ", ", ", " then ") for _ in parts[1:]]
    s = parts[0] + "".join(sep + p for sep, p in zip(seps, parts[1:], strict=True))
    return an.finish(s)


def subgoal_sentence(an: Annotator, sg: dict, carrying: str | None) -> str:
    """A step sentence for one interaction subgoal."""
    k = sg["kind"]
    terse = an.verbose < 0.25 and an.rng.random() < 0.5
    if k == "pickup":
        o = an.name(sg["obj"], sg.get("sliced", False))
        r = an.name(sg["recep"])
        if sg.get("carrying"):
            return an.finish(an.pick(f"pick up the {o} with the {carrying} in it", f"pick up the {o}",
                                     f"take the {o} with the {carrying}", f"lift the {o}"))
        if terse:
            return an.finish(an.pick(f"pick up the {o}", f"grab the {o}", f"take {o}"))
        if sg["recep"] in ("Fridge", "Cabinet", "Drawer", "Microwave"):
            return an.finish(an.pick(f"open the {r}, take out the {o} and close the {r}",
                                     f"take the {o} out of the {r}", f"open the {r} and pick up the {o}, then close it",
                                     f"grab the {o} from inside the {r}"))
        near = sg.get("near")
        if near and an.rng.random() < 0.2 + 0.4 * an.verbose:
            rel = relation(an, near)
            return an.finish(an.pick(f"pick up the {o} {rel}", f"take the {o} {rel} on the {r}",
                                     f"grab the {o} that is {rel}"))
        return an.finish(an.pick(f"pick up the {o} from the {r}", f"take the {o} off the {r}",
                                 f"grab the {o} {prep(sg['recep'])} the {r}", f"pick up the {o}",
                                 f"pick the {o} up from the {r}", f"take the {o} that is {prep(sg['recep'])} the {r}"))
    if k == "put":
        o = an.name(sg["obj"], sg.get("sliced", False))
        r = an.name(sg["recep"])
        p = prep(sg["recep"])
        if terse:
            return an.finish(an.pick(f"put it {p} the {r}", f"place the {o} {p} the {r}", f"put {o} down"))
        if sg["recep"] in ("Fridge", "Cabinet", "Drawer", "Microwave"):
            return an.finish(an.pick(f"open the {r}, put the {o} inside and close the {r}",
                                     f"put the {o} in the {r}", f"place the {o} inside the {r} and shut it"))
        if sg["recep"] == "GarbageCan":
            return an.finish(an.pick(f"throw the {o} in the {r}", f"drop the {o} into the {r}", f"put the {o} in the {r}"))
        return an.finish(an.pick(f"put the {o} {p} the {r}", f"place the {o} {p} the {r}",
                                 f"set the {o} down {p} the {r}", f"put the {o} down {p} the {r}",
                                 f"leave the {o} {p} the {r}"))
    o = an.name(sg["obj"])
    if k == "slice":
        knife = an.name("Knife")
        return an.finish(an.pick(f"slice the {o}", f"cut the {o} into slices", f"use the {knife} to cut the {o}",
                                 f"slice up the {o} with the {knife}", f"cut the {o}"))
    if k == "heat":
        mw = an.name("Microwave")
        return an.finish(an.pick(f"heat the {o} in the {mw}, then take it out",
                                 f"put the {o} in the {mw}, turn it on, then take the {o} back out",
                                 f"cook the {o} in the {mw}", f"warm the {o} up in the {mw} and remove it",
                                 f"microwave the {o}"))
    if k == "cool":
        fr = an.name("Fridge")
        return an.finish(an.pick(f"chill the {o} in the {fr} and take it out again",
                                 f"put the {o} in the {fr}, close the door, then take it out",
                                 f"cool the {o} in the {fr}", f"place the {o} in the {fr} to cool it, then remove it"))
    if k == "clean":
        s = an.name("SinkBasin")
        return an.finish(an.pick(f"rinse the {o} in the {s} and pick it back up", f"wash the {o} in the {s}",
                                 f"put the {o} in the {s}, turn the water on and off, then take it out",
                                 f"clean the {o} under the faucet", f"rinse off the {o}"))
    if k == "toggle":
        return an.finish(an.pick(f"turn on the {o}", f"switch the {o} on", f"turn the {o} on", "turn the light on",
                                 f"switch on the {o}"))
    raise ValueError(k)


def goal_sentence(an: Annotator, spec: Any) -> str:
    """The task_desc: what the whole task achieves."""
    t = spec.task_type
    sl = spec.object_sliced
    o = an.name(spec.object_target, sl)
    par = an.name(spec.parent_target) if spec.parent_target else ""
    p = prep(spec.parent_target) if spec.parent_target else ""
    if t == "pick_and_place_simple":
        s = an.pick(f"put a {o} {p} the {par}", f"move the {o} to the {par}", f"place the {o} {p} the {par}",
                    f"put the {o} {p} the {par}")
    elif t == "pick_two_obj_and_place":
        ps = plural(o)
        s = an.pick(f"put two {ps} {p} the {par}", f"place both {ps} {p} the {par}",
                    f"move two {ps} to the {par}")
    elif t == "look_at_obj_in_light":
        lamp = an.name(spec.toggle_target)
        s = an.pick(f"look at the {o} under the {lamp}", f"examine the {o} by the light of the {lamp}",
                    f"pick up the {o} and turn on the {lamp}", f"inspect the {o} in the light")
    elif t == "pick_clean_then_place_in_recep":
        s = an.pick(f"put a clean {o} {p} the {par}", f"wash the {o} and put it {p} the {par}",
                    f"rinse a {o} and place it {p} the {par}")
    elif t == "pick_heat_then_place_in_recep":
        s = an.pick(f"put a heated {o} {p} the {par}", f"warm up the {o} and put it {p} the {par}",
                    f"microwave the {o}, then place it {p} the {par}", f"put a hot {o} {p} the {par}")
    elif t == "pick_cool_then_place_in_recep":
        s = an.pick(f"put a cold {o} {p} the {par}", f"chill the {o} and place it {p} the {par}",
                    f"put a chilled {o} {p} the {par}")
    else:
        m = an.name(spec.mrecep_target)
        s = an.pick(f"put the {m} with the {o} {p} the {par}", f"move a {o} in a {m} to the {par}",
                    f"place a {m} containing a {o} {p} the {par}")
    return an.finish(s)


def annotate(task: Any, rng: random.Random, n: int) -> list[dict]:
    """``n`` annotations for a planned task (turk_annotations.anns entries)."""
    anns = []
    subgoals = task.roles["subgoals"]
    segs = {s["high_idx"]: s for s in task.plan.segments}
    for _ in range(n):
        an = Annotator(random.Random(rng.random()))
        descs = []
        carrying = None
        for idx, sg in enumerate(subgoals):
            if sg["kind"] == "goto":
                seg = segs[idx]
                # annotators mostly name the furniture they walk to, sometimes the object itself
                furniture = an.rng.random() < 0.65
                dest = seg["where"] if furniture else seg["target"]
                near = seg.get("near") if furniture or seg["where"] == seg["target"] else None
                descs.append(goto_sentence(an, seg["acts"], an.name(dest), near))
            else:
                if sg["kind"] == "put" and task.spec.mrecep_target and sg["recep"] == task.spec.mrecep_target:
                    carrying = an.name(sg["obj"], sg.get("sliced", False))
                descs.append(subgoal_sentence(an, sg, carrying))
        worker = "".join(rng.choice("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789") for _ in range(13))
        hit = "".join(rng.choice("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789") for _ in range(30))
        anns.append({"assignment_id": f"A{worker}_{hit}", "high_descs": descs,
                     "task_desc": goal_sentence(an, task.spec), "votes": [1, 1, 1]})
    return anns
