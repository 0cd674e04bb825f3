"""First fatal error of each failed episode, as in the paper's supplementary error table.

The definitions, over one episode's rows of steps.parquet ordered by ``t``:

Fatal subtask k
    The ``subtask`` of the last step, i.e. the subtask still current when the episode ended. Its
    segment is the longest run of final steps whose ``subtask`` is k. A row records the state
    after its action (as stages/evaluate writes it), so the segment's first row is the action that
    finished subtask k - 1; it is not counted among k's interactions.

Failure type
    - *interaction failure*: somewhere in the segment the agent got within reach of k's target
      (``target_reachable``, or ``target_distance`` <= ``reach_distance``, ALFRED's 1.5 m) but the
      subtask never completed; the failure point is the first such step.
    - *navigation failure*: it never got within reach in the segment; the failure point is the
      segment's first step.

What it did next
    Four patterns are searched from the failure point to the end of the episode; the one that
    starts first wins (ties go collision, other object, next subtask, wander):

    - *collision* (stuck against obstacles): ``collision_run`` consecutive failed MoveAhead, two
      or more that end the episode (ALFRED's limit of failed actions stopped it mid-bump), or a
      loop (below) that contains a failed MoveAhead and no successful one. Onset: its first step.
    - *interaction with another object*: an interaction action that touched an object
      (``object_id`` set) that is not a target of subtask k. With the expert plan (prepare's
      actions table) that means the plan does not do that action on an object of that type in
      subtask k (a navigation subtask does none, so any interaction there is unneeded), nor only
      in a later subtask (that is moving on, below); a slice counts as its whole object. Without
      the plan it means k's target was not reachable at that step, so it cannot have been touched.
    - *next subtask* (navigate to the next subtask's location): within ``approach_window`` steps
      ``next_target_distance`` falls by at least ``approach_m`` and by at least ``approach_margin``
      more than ``target_distance`` falls, while the current target never comes closer, ending
      outside any loop. Of the approaches that complete first, the one that starts latest counts;
      its onset is its first step that brings the next target closer. Or, with the plan, an
      interaction only a later subtask does: on an object of a type only later subtasks handle,
      or, in an interaction subtask, an action k does not need but a later subtask does (onset:
      that step).
    - *wander endlessly*: a block of p <= ``wander_max_period`` actions repeated
      ``wander_repeats`` times in a row, each action with the same outcome and the same resulting
      pose (x, z, rotation, horizon) as the one p steps later (a loop; a run of successful
      MoveAhead never is one). Onset: the loop's start.
    - *other*: none of these (e.g. it stopped early, or ran out of steps without a pattern).

Successful episodes are "no error"; crashed episodes are counted apart and not classified.

Fed at the onset (next subtask errors of runs that recorded the tracker's ``fed`` sentences)
    Whether the tracker still fed the failing subtask k's sentence when the agent set off for the
    next subtask: *failing* (k among the fed sentences: the agent went on by itself), *later* (only
    later sentences: the tracker had moved on), split by the verdict of the last step that still
    fed k or earlier: *checked* (a milestone check passed while the world's subtask k was not
    done), *skipped* (the check failed ``skip_after_fails`` times) or *other*; or *earlier*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from stages.actions import STOP, is_interaction
from stages.report.inputs import Plan, object_type
from stages.report.params import ErrorParams

NO_ERROR, CRASHED = "none", "crashed"
FAILURES = ("interaction", "navigation")
NEXT = ("collision", "other_object", "wander", "next_subtask", "other")
# Tie-break order when two patterns start on the same step.
_PRIORITY = {"collision": 0, "other_object": 1, "next_subtask": 2, "wander": 3}
_POSE_TOL = 1e-3
# During an approach to the next target the current one may not come closer (m, beyond noise).
_CLOSER_TOL = 0.05
# What the tracker fed when a next subtask error began (see "Fed at the onset" above).
FED_LABELS = {
    "failing": "the failing step (the agent went on by itself)",
    "later_checked": "a later step, after a check passed",
    "later_skipped": "a later step, after the failing step was skipped",
    "later_other": "a later step (no check or skip recorded)",
    "earlier": "an earlier step",
}


@dataclass(frozen=True)
class FatalError:
    """One episode's first fatal error; ``next`` is '' for successful or crashed episodes."""

    failure: str  # "interaction" | "navigation" | "none" | "crashed"
    next: str  # one of NEXT, or ""
    subtask: int = -1
    t_fail: int = -1  # t of the failure point
    t_next: int = -1  # t where the next-action pattern starts (-1: other)


@dataclass
class EpisodeSteps:
    """One episode's steps as arrays, ordered by t."""

    t: np.ndarray  # (n,) int
    subtask: np.ndarray  # (n,) int
    action: np.ndarray  # (n,) object (str)
    action_code: np.ndarray  # (n,) int, equal codes = equal actions
    object_id: np.ndarray  # (n,) object (str or None)
    success: np.ndarray  # (n,) bool
    x: np.ndarray  # (n,) float
    z: np.ndarray  # (n,) float
    rotation: np.ndarray  # (n,) int
    horizon: np.ndarray  # (n,) int
    target_distance: np.ndarray  # (n,) float, NaN = no target
    target_reachable: np.ndarray  # (n,) bool
    next_distance: np.ndarray  # (n,) float, NaN = no next subtask
    fed: np.ndarray | None = None  # (n,) object (sentence indices), None = not recorded
    verdict: np.ndarray | None = None  # (n,) object (str), None = not recorded

    @classmethod
    def from_frame(cls, df: pd.DataFrame) -> EpisodeSteps:
        """One episode's rows (any order)."""
        return cls.all_of(df.sort_values("t", kind="stable"))

    @classmethod
    def all_of(cls, df: pd.DataFrame) -> EpisodeSteps:
        """Every row of ``df`` as arrays, in the frame's order (slice it per episode)."""
        codes = df["action_code"].to_numpy() if "action_code" in df else pd.factorize(df["action"])[0]
        return cls(
            t=df["t"].to_numpy(),
            subtask=df["subtask"].to_numpy(),
            action=df["action"].to_numpy(dtype=object),
            action_code=np.asarray(codes),
            object_id=df["object_id"].to_numpy(dtype=object),
            success=df["success"].to_numpy(dtype=bool),
            x=df["agent_x"].to_numpy(dtype=float),
            z=df["agent_z"].to_numpy(dtype=float),
            rotation=df["rotation"].to_numpy(),
            horizon=df["horizon"].to_numpy(),
            target_distance=df["target_distance"].to_numpy(dtype=float),
            target_reachable=df["target_reachable"].fillna(False).to_numpy(dtype=bool),
            next_distance=df["next_target_distance"].to_numpy(dtype=float),
            fed=df["fed"].to_numpy(dtype=object) if "fed" in df else None,
            verdict=df["verdict"].to_numpy(dtype=object) if "verdict" in df else None,
        )

    def rows(self, start: int, stop: int) -> EpisodeSteps:
        """Rows start..stop-1 (views, no copies)."""
        return EpisodeSteps(**{f: None if getattr(self, f) is None else getattr(self, f)[start:stop]
                               for f in self.__dataclass_fields__})

    def __len__(self) -> int:
        return len(self.t)


def _run_starts(ok: np.ndarray, length: int) -> np.ndarray:
    """Indices i where ok[i : i + length] is all True."""
    if length <= 0:
        return np.arange(len(ok) + 1)
    if len(ok) < length:
        return np.empty(0, dtype=int)
    c = np.concatenate([[0], np.cumsum(ok, dtype=np.int64)])
    return np.flatnonzero(c[length:] - c[:-length] == length)


def _run_end(ok: np.ndarray, start: int) -> int:
    """First index >= start where ok is False (len(ok) if none)."""
    rest = np.flatnonzero(~ok[start:])
    return start + int(rest[0]) if len(rest) else len(ok)


def find_loop(ep: EpisodeSteps, w0: int, p: ErrorParams) -> tuple[int, int, bool] | None:
    """The earliest loop starting at or after index w0: (start, end, stuck) or None."""
    n = len(ep)
    pose = (ep.x, ep.z, ep.rotation, ep.horizon)  # after each action
    best: tuple[int, int, bool] | None = None
    for period in range(1, p.wander_max_period + 1):
        need = p.wander_repeats * period  # steps the repeated block spans
        if n - w0 < need:
            break
        sl, sr = slice(w0, n - period), slice(w0 + period, n)
        same = (
            (ep.action_code[sl] == ep.action_code[sr]) & (ep.success[sl] == ep.success[sr]) & (ep.action[sl] != STOP)
        )
        for a in pose:
            same &= np.abs(a[sl] - a[sr]) < _POSE_TOL
        # step m and step m + period: same action, same outcome, same resulting pose, for every m
        # of all but the last repetition
        starts = _run_starts(same, need - period)
        if not len(starts):
            continue
        s = int(starts[0])
        start = w0 + s
        if best is not None and start >= best[0]:
            continue
        end = w0 + _run_end(same, s) + period
        block = slice(start, start + period)
        moves = ep.action[block] == "MoveAhead"
        stuck = bool(np.any(moves & ~ep.success[block]) and not np.any(moves & ep.success[block]))
        best = (start, end, stuck)
    return best


def find_collision_run(ep: EpisodeSteps, w0: int, p: ErrorParams) -> int | None:
    """Index of the first of collision_run consecutive failed MoveAhead at or after w0, or of a
    run of at least two that the episode ends on (ALFRED's failure limit stopped it mid-bump)."""
    bumps = (ep.action[w0:] == "MoveAhead") & ~ep.success[w0:]
    starts = _run_starts(bumps, p.collision_run)
    if len(starts):
        return w0 + int(starts[0])
    tail = len(bumps) - (np.flatnonzero(~bumps)[-1] + 1 if (~bumps).any() else 0)
    return w0 + len(bumps) - tail if tail >= 2 else None


def _family(object_type: str) -> str:
    """A slice counts as its whole object: 'LettuceSliced' -> 'Lettuce'."""
    return object_type[: -len("Sliced")] if object_type.endswith("Sliced") else object_type


@dataclass(frozen=True)
class Needs:
    """What the plan does in subtask k and after it: (action, object family) pairs."""

    here: frozenset[tuple[str, str]]
    later: frozenset[tuple[str, str]]

    @classmethod
    def of(cls, subs: dict[int, frozenset[tuple[str, str]]], k: int) -> Needs:
        def fam(pairs):
            return frozenset((a, _family(t)) for a, t in pairs)

        return cls(fam(subs.get(k, frozenset())), fam(p for j, v in subs.items() if j > k for p in v))

    def verdict(self, action: str, family: str) -> str:
        """'ok' (k's own), 'ahead' (only a later subtask's) or 'other' for one interaction."""
        if (action, family) in self.here:
            return "ok"
        here_types = {t for _, t in self.here}
        here_actions = {a for a, _ in self.here}
        if (action, family) in self.later or family in {t for _, t in self.later} - here_types:
            return "ahead"
        # An interaction subtask's agent doing an action only later subtasks do has moved on.
        if self.here and action not in here_actions and action in {a for a, _ in self.later}:
            return "ahead"
        return "other"


def find_interactions(ep: EpisodeSteps, w0: int, needs: Needs | None) -> tuple[int | None, int | None]:
    """First interactions at or after w0 that are another object's, and a later subtask's.

    With the plan (``needs``), an interaction is k's own when the plan does that action on an
    object of that family in subtask k; it is moving on when only a later subtask does it (its
    object, or an action k does not need); anything else is another object. Without the plan, an
    interaction while k's target was out of reach is another object.
    """
    ahead = None
    for i in range(w0, len(ep)):
        act, oid = ep.action[i], ep.object_id[i]
        if not is_interaction(act) or not isinstance(oid, str) or not oid:
            continue
        if needs is None:
            if not ep.target_reachable[i]:
                return i, ahead
            continue
        v = needs.verdict(str(act), _family(object_type(oid)))
        if v == "other":
            return i, ahead
        if v == "ahead" and ahead is None:
            ahead = i
    return None, ahead


def find_approach(ep: EpisodeSteps, w0: int, p: ErrorParams, loop: tuple[int, int, bool] | None) -> int | None:
    """Index where the agent starts heading for the next subtask's target (see the module doc).

    An approach over steps i..j: the next target's distance falls by approach_m, by approach_margin
    more than the current target's, and the current target never gets closer than it was at i (so
    walking past the current target toward the next one is not moving on). Of the approaches that
    complete first, the one starting latest is taken; its onset is its first step that actually
    brings the next target closer.
    """
    nd = ep.next_distance[w0:]
    cd = np.nan_to_num(ep.target_distance[w0:], nan=0.0)
    m = len(nd)
    if m < 2 or np.all(np.isnan(nd)):
        return None
    in_loop = np.zeros(m, dtype=bool)
    if loop is not None:
        in_loop[max(loop[0] - w0, 0) : max(loop[1] - w0, 0)] = True
    low = cd.copy()  # low[i] = min(cd[i..i+lag]) as lag grows
    oks = []
    with np.errstate(invalid="ignore"):
        for lag in range(1, min(p.approach_window, m - 1) + 1):
            low = np.minimum(low[:-1], cd[lag:])
            dn = nd[:-lag] - nd[lag:]
            dc = cd[:-lag] - cd[lag:]
            ok = (dn >= p.approach_m) & (dn - dc >= p.approach_margin) & ~in_loop[lag:]
            oks.append(ok & (low >= cd[:-lag] - _CLOSER_TOL))
    # The first step j at which some approach i..j is complete, and of those the latest start i:
    # the last leg of the approach, not an earlier drift that happens to qualify.
    ends = [int(np.flatnonzero(ok)[0]) + lag for lag, ok in enumerate(oks, start=1) if ok.any()]
    if not ends:
        return None
    j = min(ends)
    start = next(j - lag for lag, ok in enumerate(oks, start=1) if 0 <= j - lag < len(ok) and ok[j - lag])
    with np.errstate(invalid="ignore"):
        closer = np.flatnonzero(nd[start + 1 : j + 1] < nd[start:j] - 1e-6)
    return w0 + start + 1 + int(closer[0]) if len(closer) else w0 + start


def classify(
    ep: EpisodeSteps,
    success: bool,
    crashed: bool,
    params: ErrorParams,
    plan: Plan | None = None,
    task: str = "",
) -> FatalError:
    """The first fatal error of one episode (see the module docstring for the definitions)."""
    if crashed:
        return FatalError(CRASHED, "")
    if success:
        return FatalError(NO_ERROR, "")
    n = len(ep)
    if n == 0:
        return FatalError("navigation", "other")
    k = int(ep.subtask[-1])
    changes = np.flatnonzero(ep.subtask != k)
    s0 = int(changes[-1]) + 1 if len(changes) else 0
    with np.errstate(invalid="ignore"):
        close = ep.target_reachable[s0:] | (ep.target_distance[s0:] <= params.reach_distance)
    if close.any():
        failure, w0 = "interaction", s0 + int(np.argmax(close))
    else:
        failure, w0 = "navigation", s0

    subs = plan.get(task) if plan is not None else None
    needs = Needs.of(subs, k) if subs is not None else None
    loop = find_loop(ep, w0, params)
    onsets: dict[str, int] = {}
    bump = find_collision_run(ep, w0, params)
    if loop is not None and loop[2]:
        bump = loop[0] if bump is None else min(bump, loop[0])
    if bump is not None:
        onsets["collision"] = bump
    # Rows hold the state after their action, so the segment's first row is the action that
    # finished subtask k - 1: it is not one of k's interactions.
    other, ahead = find_interactions(ep, max(w0, s0 + 1) if s0 > 0 else w0, needs)
    if other is not None:
        onsets["other_object"] = other
    approach = find_approach(ep, w0, params, loop)
    if ahead is not None:
        approach = ahead if approach is None else min(approach, ahead)
    if approach is not None:
        onsets["next_subtask"] = approach
    if loop is not None and not loop[2]:
        onsets["wander"] = loop[0]
    if not onsets:
        return FatalError(failure, "other", k, int(ep.t[w0]))
    nxt = min(onsets, key=lambda c: (onsets[c], _PRIORITY[c]))
    return FatalError(failure, nxt, k, int(ep.t[w0]), int(ep.t[onsets[nxt]]))


def fed_at_onset(ep: EpisodeSteps, fe: FatalError) -> str:
    """For a next subtask error, which sentences the tracker fed at its onset (a FED_LABELS key);
    '' for other errors or where the run recorded no fed sentences."""
    if fe.next != "next_subtask" or ep.fed is None or ep.verdict is None:
        return ""
    i = int(np.searchsorted(ep.t, fe.t_next))
    fed, k = list(ep.fed[i]), fe.subtask
    if not fed:
        return ""
    if k in fed:
        return "failing"
    if max(fed) < k:
        return "earlier"
    for j in range(i - 1, -1, -1):  # the last step that still fed k or earlier: what moved the tracker on
        if len(ep.fed[j]) and min(ep.fed[j]) <= k:
            v = str(ep.verdict[j])
            return "later_skipped" if v.startswith("skipped") else "later_checked" if v.startswith("reached") \
                else "later_other"
    return "later_other"


def classify_run(
    episodes: pd.DataFrame,
    steps: pd.DataFrame,
    params: ErrorParams,
    plan: Plan | None = None,
) -> pd.DataFrame:
    """Per episode of a run: task, repeat_idx, failure, next, subtask, t_fail, t_next, fed (see
    fed_at_onset)."""
    steps = steps.sort_values(["task", "repeat_idx", "t"], kind="stable").reset_index(drop=True)
    steps = steps.assign(action_code=pd.factorize(steps["action"])[0])
    arrays = EpisodeSteps.all_of(steps)
    # (task, repeat_idx) -> the row range of its steps in the sorted frame.
    keys = list(zip(steps["task"], steps["repeat_idx"].astype(int), strict=True))
    bounds: dict[tuple[str, int], tuple[int, int]] = {}
    for i, key in enumerate(keys):
        lo, _ = bounds.get(key, (i, i))
        bounds[key] = (lo, i + 1)
    empty = arrays.rows(0, 0)
    rows = []
    for task, rep, success, crashed in episodes[["task", "repeat_idx", "success", "crashed"]].itertuples(
        index=False
    ):
        fed = ""
        if success or crashed:
            fe = classify(empty, bool(success), bool(crashed), params)
        else:
            lo, hi = bounds.get((task, int(rep)), (0, 0))
            ep = arrays.rows(lo, hi)
            fe = classify(ep, False, False, params, plan, str(task))
            fed = fed_at_onset(ep, fe)
        rows.append((task, int(rep), fe.failure, fe.next, fe.subtask, fe.t_fail, fe.t_next, fed))
    return pd.DataFrame(rows, columns=["task", "repeat_idx", "failure", "next", "subtask", "t_fail", "t_next", "fed"])
