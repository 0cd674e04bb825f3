"""Milestone labels for ALFRED step sentences, derived from the trajectory's metadata (no hand labels).

The rules (paper section 3.1.1 and its supplementary "Milestone Builder"):

1. Step sentence ``i`` of an annotation (``high_descs[i]``) belongs to subgoal ``i`` of
   ``plan.high_pddl`` (the closing NoOp has no sentence). An annotation whose sentence count differs
   from its subgoal count cannot be aligned and is left out of training and scoring (counted).
2. ``GotoLocation`` gives one navigation target: its destination, ``discrete_action.args[0]``.
   When the destination is a small object the sentence often names the furniture it stands on, so
   if the destination is not named the alignment tries, in order, the receptacle and then the object
   of the next subgoal's planner action (where the agent really goes), then the receptacles that
   object (or the destination object) stands in elsewhere in the plan, and tags the first found.
   If none of those is named either, the target is the named object class with an instance
   nearest to the agent's pose at the end of the subgoal (``planner_action.location``, within
   ``NEAR_M`` metres; instances from the plan's objectIds, ``object_poses`` and the floor plan's
   ``layouts/FloorPlanN-openable.json``): the landmark the annotator walked to.
3. Every other subgoal gives interaction targets: the objects the agent *newly* interacts with in
   that subgoal's low actions (api ``objectId``; for ``PutObject`` the ``receptacleObjectId``), in
   order, without the object it already holds when the subgoal starts. Hence picking a potato from
   a closed fridge tags potato and fridge (OpenObject, PickupObject, CloseObject); PutObject tags the
   receptacle, not the held object; Heat tags the microwave, Cool the fridge, Clean the sink basin
   and the faucet, Slice the sliced object, Toggle the lamp. A subgoal with no object action falls
   back to its discrete arguments. The class of an objectId is its first field, or for compound ids
   (``Sink|..|SinkBasin``, ``Apple|..|AppleSliced_1``) the last field without its ``_N`` suffix.
4. Each target class is aligned to the sentence's words through the lexicon
   (:mod:`stages.tag.lexicon`: class-name splits, curated synonyms, WordNet lemmas): the first
   occurrence of its highest-priority phrase, grown to the longest phrase of the class that covers
   it ("tennis racquet", "bar of soap", "slice of potato"), passing over occurrences inside another
   class's phrase ("toilet" in "toilet paper") unless there is no other; targets never
   share a word. An *interaction* target the sentence does not name falls back to the first
   word naming another class of the same kind (:data:`KINDS`: furniture and fixed receptacles,
   appliances, dishes, food, utensils, ...) that is no other target and not the object the agent
   already holds: annotators say "the shelf" for a cart's shelf, "the cup" for a bowl, "the
   microwave" for the fridge they mixed it up with; the word is still the sentence's name
   for the object acted on. A target still not found is unaligned (the sentence keeps its other
   targets); coverage counts sentences with at least one aligned target.
5. Aligned targets become BIOES tags with the types ``nav`` and ``inter`` (S- for one word,
   B-/I-/E- for longer spans, O elsewhere).
"""

from __future__ import annotations

import collections
import functools
import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from stages.alfred.records import Subgoal, Trajectory
from stages.tag.lexicon import Lexicon, canonical_class, words

NEAR_M = 2.0  # metres from the subgoal's end pose within which a named landmark counts as the destination
GRID_M = 0.25  # ALFRED's location grid step

# Kinds of ALFRED classes that annotators name for one another (rule 4's interaction fallback);
# a class may belong to several kinds.
KINDS: tuple[frozenset[str], ...] = tuple(frozenset(k) for k in (
    # furniture and fixed receptacles an object is put on or taken from
    ("CounterTop", "DiningTable", "SideTable", "CoffeeTable", "Desk", "Dresser", "Shelf", "Cart", "TVStand",
     "Ottoman", "Sofa", "ArmChair", "Bed", "Sink", "SinkBasin", "Bathtub", "BathtubBasin", "Cabinet", "Drawer"),
    ("Fridge", "Microwave", "StoveBurner", "CoffeeMachine"),  # appliances
    ("Cup", "Mug", "Bowl", "Pot", "Pan", "Plate", "Vase", "Kettle", "WateringCan", "Glassbottle"),  # dishes
    ("Apple", "Tomato", "Potato", "Egg", "Lettuce", "Bread"),  # food
    ("AppleSliced", "TomatoSliced", "PotatoSliced", "LettuceSliced", "BreadSliced"),
    ("Knife", "ButterKnife", "Fork", "Spoon", "Ladle", "Spatula"),  # utensils
    ("Pen", "Pencil"),
    ("SaltShaker", "PepperShaker"),
    ("Cloth", "HandTowel", "Towel", "DishSponge", "SoapBar"),
    ("SprayBottle", "SoapBottle", "WineBottle", "Glassbottle", "Vase"),  # bottles
    ("DeskLamp", "FloorLamp"),
    ("CellPhone", "RemoteControl", "Laptop", "CD", "KeyChain", "CreditCard", "Watch", "AlarmClock"),
    ("Book", "Newspaper"),
    ("Box", "TissueBox"),
))


def kin(cls: str) -> list[str]:
    """Classes of the same kind as ``cls`` (rule 4's fallback), in a fixed order, without ``cls``."""
    return sorted({c for k in KINDS if cls in k for c in k} - {cls})


TYPES = ("nav", "inter")
LABELS = ("O",) + tuple(f"{p}-{t}" for t in TYPES for p in ("B", "I", "E", "S"))


def object_class(object_id: str) -> str:
    """'Apple|+01.17|+00.82|-01.65' -> 'Apple'; 'Sink|..|SinkBasin' -> 'SinkBasin'; '..|AppleSliced_1' -> 'AppleSliced'."""
    parts = object_id.split("|")
    if len(parts) > 4:
        return parts[-1].split("_", 1)[0]
    return parts[0]


@dataclass(frozen=True)
class Entity:
    """One target mention: type, word span [start, end) and the class it names."""

    type: str
    start: int
    end: int
    cls: str = ""


@dataclass
class Example:
    """One step sentence with its gold targets and their alignment."""

    task: str
    split: str
    repeat_idx: int
    high_idx: int
    sentence: str
    words: list[str]
    targets: list[tuple[str, str]]  # (type, class) from the metadata
    entities: list[Entity] = field(default_factory=list)

    @property
    def tags(self) -> list[str]:
        return bioes(len(self.words), self.entities)

    @property
    def aligned(self) -> bool:
        """At least one target found in the sentence."""
        return bool(self.entities)

    @property
    def fully_aligned(self) -> bool:
        return len(self.entities) == len(self.targets)


def held_at_start(traj: Trajectory, subgoal: Subgoal) -> str | None:
    """The objectId the agent holds when ``subgoal`` starts (None: empty hands)."""
    held: str | None = None
    for a in traj.low_actions:
        if a.high_idx >= subgoal.high_idx:
            break
        held = _after(a.action, a.object_id, held)
    return held


def subgoal_targets(traj: Trajectory, subgoal: Subgoal, known_classes: Iterable[str] = ()) -> list[tuple[str, str]]:
    """(type, class) targets of one subgoal by rules 2-3 of the module docstring."""
    known = list(known_classes)
    if subgoal.action == "GotoLocation":
        args = [a for a in subgoal.args if a]
        return [("nav", canonical_class(args[0], known))] if args else []
    start_held = held_at_start(traj, subgoal)
    ids: list[str] = []
    for a in traj.low_actions:
        if a.high_idx != subgoal.high_idx:
            continue
        oid = a.receptacle_object_id if a.action == "PutObject" else a.object_id
        if oid and oid != start_held and oid not in ids:
            ids.append(oid)
    classes = list(dict.fromkeys(object_class(i) for i in ids))
    if not classes:
        classes = [canonical_class(a, known) for a in subgoal.args[-1:] if a]
    return [("inter", c) for c in classes]


def _after(action: str, object_id: str | None, held: str | None) -> str | None:
    if action == "PickupObject" and object_id:
        return object_id
    if action == "PutObject":
        return None
    return held


def nav_fallbacks(traj: Trajectory, subgoal: Subgoal) -> list[str]:
    """Rule 2's fallbacks: the next subgoal's receptacle and object, then the receptacle that object
    (or the destination object) stands in elsewhere in the plan, nearest subgoal first."""
    subgoals = traj.real_subgoals
    nxt = [s for s in subgoals if s.high_idx == subgoal.high_idx + 1]
    out: list[str] = []
    objects = {a.lower() for a in subgoal.args if a}
    if nxt:
        pa = nxt[0].planner_action
        for key in ("coordinateReceptacleObjectId", "coordinateObjectId"):
            v = pa.get(key)
            if isinstance(v, list) and v and isinstance(v[0], str):
                out.append(v[0])
        v = pa.get("coordinateObjectId")
        if isinstance(v, list) and v and isinstance(v[0], str):
            objects.add(v[0].lower())
    for sg in sorted(subgoals, key=lambda s: (abs(s.high_idx - subgoal.high_idx), s.high_idx)):
        obj = sg.planner_action.get("coordinateObjectId")
        rec = sg.planner_action.get("coordinateReceptacleObjectId")
        if (isinstance(obj, list) and obj and isinstance(obj[0], str) and obj[0].lower() in objects
                and isinstance(rec, list) and rec and isinstance(rec[0], str)):
            out.append(rec[0])
    return list(dict.fromkeys(out))


def _xz(object_id: str) -> tuple[float, float] | None:
    parts = object_id.split("|")
    try:
        return float(parts[1]), float(parts[3])
    except (IndexError, ValueError):
        return None


def scene_instances(traj: Trajectory, layouts_dir: Path | None = None) -> list[tuple[str, float, float]]:
    """(class, x, z) of the objects the metadata places in the scene (see rule 2's last fallback)."""
    ids: set[str] = set()
    for a in traj.low_actions:
        ids.update(i for i in (a.object_id, a.receptacle_object_id) if i)
    for sg in traj.subgoals:
        ids.update(v for k, v in sg.planner_action.items() if k.endswith("bjectId") and isinstance(v, str))
    out = []
    for i in ids:
        xz = _xz(i)
        if xz:
            out.append((object_class(i), *xz))
    out += [(op.object_type, op.position[0], op.position[2]) for op in traj.scene.object_poses]
    if layouts_dir is not None:
        out += _openable(Path(layouts_dir) / f"{traj.scene.floor_plan}-openable.json")
    return out


@functools.lru_cache(maxsize=512)
def _openable(path: Path) -> tuple[tuple[str, float, float], ...]:
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return ()
    return tuple((object_class(i), *xz) for i in doc if isinstance(i, str) and (xz := _xz(i)))


def end_pose(subgoal: Subgoal) -> tuple[float, float] | None:
    """The agent's (x, z) in metres at the end of a GotoLocation ('loc|x|z|rotation|horizon' in grid steps)."""
    loc = subgoal.planner_action.get("location")
    if not isinstance(loc, str):
        return None
    parts = loc.split("|")
    try:
        return float(parts[1]) * GRID_M, float(parts[2]) * GRID_M
    except (IndexError, ValueError):
        return None


def nearest_named(tokens: Sequence[str], lexicon: Lexicon, instances: Sequence[tuple[str, float, float]],
                  pose: tuple[float, float], taken: set[int]) -> tuple[str, tuple[int, int]] | None:
    """The named class with an instance nearest ``pose`` (within NEAR_M), and where it is named."""
    best: tuple[float, str] | None = None
    for cls, x, z in instances:
        d = math.hypot(x - pose[0], z - pose[1])
        if d <= NEAR_M and (best is None or d < best[0]):
            if lexicon.find(tokens, cls, taken) is not None:
                best = (d, cls)
    if best is None:
        return None
    return best[1], lexicon.find(tokens, best[1], taken)  # type: ignore[return-value]


def align(tokens: Sequence[str], targets: Sequence[tuple[str, str]], lexicon: Lexicon,
          fallbacks: Sequence[str] = (), near: tuple[Sequence[tuple[str, float, float]], tuple[float, float]] | None = None,
          held: str | None = None) -> list[Entity]:
    """Rule 4: place each target on the words that name it (unfound targets are skipped).

    ``fallbacks`` are rule 2's alternative classes for a navigation target that is not named;
    ``near`` (scene instances, end pose) enables rule 2's nearest-named-landmark fallback;
    ``held`` is the class the agent holds, never an interaction target's stand-in.
    """
    named: set[int] = set()  # words naming a target or the held object: no kin stand-in goes there
    for cls in [c for _, c in targets] + ([held] if held else []):
        span = lexicon.find(tokens, cls)
        if span is not None:
            named.update(range(*span))
    taken: set[int] = set()
    out = []
    for typ, cls in targets:
        span = lexicon.find(tokens, cls, taken)
        if span is None and typ == "nav":
            for alt in fallbacks:
                span = lexicon.find(tokens, alt, taken)
                if span is not None:
                    cls = alt
                    break
        if span is None and typ == "nav" and near is not None:
            hit = nearest_named(tokens, lexicon, near[0], near[1], taken)
            if hit is not None:
                cls, span = hit
        if span is None and typ == "inter":
            found = [f for c in kin(cls) if (f := lexicon.find(tokens, c, taken | named)) is not None]
            span = min(found) if found else None
        if span is None:
            continue
        taken.update(range(*span))
        out.append(Entity(typ, span[0], span[1], cls))
    return sorted(out, key=lambda e: e.start)


def bioes(n: int, entities: Iterable[Entity]) -> list[str]:
    """Rule 5: BIOES tags for ``n`` words."""
    tags = ["O"] * n
    for e in entities:
        if e.end - e.start == 1:
            tags[e.start] = f"S-{e.type}"
            continue
        tags[e.start] = f"B-{e.type}"
        for i in range(e.start + 1, e.end - 1):
            tags[i] = f"I-{e.type}"
        tags[e.end - 1] = f"E-{e.type}"
    return tags


@dataclass
class LabelStats:
    """Per split: annotations used and skipped, sentences, and alignment coverage."""

    annotations: int = 0
    skipped_annotations: int = 0
    sentences: int = 0
    aligned: int = 0
    fully_aligned: int = 0
    targets: int = 0
    aligned_targets: int = 0
    unaligned_classes: collections.Counter = field(default_factory=collections.Counter)

    def as_dict(self) -> dict:
        return {
            "annotations": self.annotations,
            "skipped_annotations": self.skipped_annotations,
            "sentences": self.sentences,
            "coverage": self.aligned / self.sentences if self.sentences else 0.0,
            "full_coverage": self.fully_aligned / self.sentences if self.sentences else 0.0,
            "target_coverage": self.aligned_targets / self.targets if self.targets else 0.0,
            "top_unaligned": dict(self.unaligned_classes.most_common(10)),
        }


def trajectory_examples(traj: Trajectory, lexicon: Lexicon, stats: LabelStats | None = None,
                        layouts_dir: Path | None = None) -> Iterator[Example]:
    """Labelled examples for every aligned-able annotation of one trajectory."""
    subgoals = traj.real_subgoals
    known = list(lexicon.phrases)
    per_subgoal = [subgoal_targets(traj, sg, known) for sg in subgoals]
    fallbacks = [nav_fallbacks(traj, sg) if sg.action == "GotoLocation" else [] for sg in subgoals]
    instances = scene_instances(traj, layouts_dir)
    poses = [end_pose(sg) if sg.action == "GotoLocation" else None for sg in subgoals]
    held = [None if sg.action == "GotoLocation" else held_at_start(traj, sg) for sg in subgoals]
    held = [object_class(h) if h else None for h in held]
    for ann in traj.annotations:
        if stats is not None:
            stats.annotations += 1
        if len(ann.high_descs) != len(subgoals):
            if stats is not None:
                stats.skipped_annotations += 1
            continue
        for sg, sentence, targets, alts, pose, hold in zip(subgoals, ann.high_descs, per_subgoal, fallbacks, poses,
                                                            held, strict=True):
            toks = words(sentence)
            ents = align(toks, targets, lexicon, alts, (instances, pose) if pose is not None else None, hold)
            ex = Example(traj.task, traj.split, ann.repeat_idx, sg.high_idx, sentence, toks, targets, ents)
            if stats is not None:
                stats.sentences += 1
                stats.aligned += ex.aligned
                stats.fully_aligned += ex.fully_aligned
                stats.targets += len(targets)
                stats.aligned_targets += len(ents)
                found = {e.type for e in ents} if len(ents) == len(targets) else {e.cls for e in ents}
                stats.unaligned_classes.update(c for t, c in targets if c not in found and t not in found)
            yield ex
