"""Tracked evaluation: drive an agent through a split's episodes under a tracker mode.

Per episode: rebuild the scene, reset the agent and tracker, then loop: perceive, let the
agent rank candidates for the instruction the tracker feeds, let the tracker pick one, step
the world, check the milestone. Results go to ``out_dir/parts/`` one unit of work at a time
(atomic files), so an interrupted run resumes where it stopped; an episode that raises is
recorded as crashed and the run goes on. The parts are merged into episodes.parquet,
steps.parquet and metrics.json at the end.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import traceback
from collections import OrderedDict
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from stages.actions import STOP, is_interaction
from stages.agents import AGENTS, LEARNED, AgentParams, make_agent
from stages.agents.protocol import Observation, Task
from stages.alfred.reader import AlfredRoot, locate, read_splits, split_tasks
from stages.artifacts import atomic_path, atomic_paths, plain_name, read_table, write_json, write_table
from stages.backends import Backend, LocalBackend
from stages.detect.inference import InferenceSettings
from stages.errors import MtrackError
from stages.evaluate.metrics import impute_unread, summarise
from stages.evaluate.monitor import PlanMonitor
from stages.evaluate.params import EvaluateParams
from stages.evaluate.recorded import replay_fields
from stages.evaluate.schemas import EPISODES, METRICS, RUN_INFO, STEPS
from stages.progress import track
from stages.threads import set_threads
from stages.track.checker import MilestoneChecker
from stages.track.milestones import BuilderMilestones, plan_targets, segments
from stages.track.modes import MODES, checks, reads_state, tracks, uses_builder
from stages.track.params import TrackParams
from stages.track.tracker import Tracker
from stages.world.goals import goal_total
from stages.world.params import WorldParams

PERCEPTIONS = ("oracle", "detector")
# Views of the current episode whose detections are kept for reuse (each holds its masks).
VIEW_CACHE = 32


@dataclass(frozen=True)
class RunSpec:
    """Everything that defines a run (its fingerprint decides whether parts can be resumed)."""

    run: str
    split: str
    agent: str
    tracker: str
    perception: str
    alfred: str
    milestones: str | None
    evaluate: EvaluateParams
    track: TrackParams
    agents: AgentParams
    world: WorldParams = field(default_factory=WorldParams)
    checkpoint: str | None = None  # a learned agent's folder (or model.pt)
    checkpoint_digest: str = ""  # its model.pt's digest: a resumed run never mixes two models
    binary_digest: str = ""  # tracker binary: its head's (binary.pt beside the agent)
    # perception=detector: the inference settings of params detect (detector_fields) and the
    # checkpoint's digest, so a resumed run never mixes two detectors or two settings.
    detector: InferenceSettings | None = None
    detector_digest: str = ""

    @property
    def learned(self) -> bool:
        return self.agent in LEARNED

    def fingerprint(self) -> str:
        return hashlib.sha256(json.dumps(self.fingerprinted(), sort_keys=True, default=str).encode()).hexdigest()[:16]

    def fingerprinted(self) -> dict[str, Any]:
        """The fields the fingerprint hashes: the spec less what may change without changing the results."""
        d = asdict(self)
        d.pop("checkpoint")  # the folder may move; the digest says which model ran
        if not reads_state(self.tracker):  # what only tracker binary reads leaves the others' fingerprints as they were
            d.pop("binary_digest")
            d["track"].pop("binary_threshold")
        if not self.track.settle_interactions:  # the paper's rule: the runs before the option keep their fingerprints
            d["track"].pop("settle_interactions")
        # The detector's digest says which one ran (its path may move); other perceptions read none.
        drop = ("workers", "chunk", "detector_checkpoint") + (() if self.perception == "detector" else ("device",))
        d["evaluate"] = {k: v for k, v in d["evaluate"].items() if k not in drop}
        if self.perception != "detector":
            d.pop("detector")
            d.pop("detector_digest")
        return d


def detector_fields(perception: str, evaluate: EvaluateParams, params_path: str | os.PathLike) -> dict[str, Any]:
    """RunSpec's detector fields for ``perception``: `mtrack detect`'s inference settings from
    ``params_path`` (section detect) and evaluate.detector_checkpoint's digest; none for the oracle."""
    if perception != "detector":
        return {}
    from stages.agents.learned.checkpoint import digest
    from stages.detect.inference import inference_settings
    from stages.detect.params import DetectParams
    from stages.params import load_section

    path = Path(evaluate.detector_checkpoint)
    # A missing checkpoint is reported by check_inputs, with the rest of the run's inputs.
    return {"detector": inference_settings(load_section(DetectParams, "detect", params_path)),
            "detector_digest": digest(path) if path.is_file() else ""}


def run_name(split: str, agent: str, tracker: str, perception: str) -> str:
    return f"{split}-{agent}-{tracker}-{perception}"


def validate(agent: str, tracker: str, perception: str) -> None:
    """Unknown names are user errors naming the flag and the known values."""
    if agent not in AGENTS:
        raise MtrackError(f"--agent: unknown agent '{agent}' (known: {', '.join(AGENTS)})")
    if tracker not in MODES:
        raise MtrackError(f"--tracker: unknown tracker '{tracker}' (known: {', '.join(MODES)})")
    if reads_state(tracker) and agent not in LEARNED:
        raise MtrackError(f"--tracker: '{tracker}' reads a learned agent's state; agent '{agent}' is scripted (use --agent "
                          f"{' or '.join(LEARNED)} with --checkpoint)")
    if perception not in PERCEPTIONS:
        raise MtrackError(f"--perception: unknown perception '{perception}' (known: {', '.join(PERCEPTIONS)})")


def episode_list(root: AlfredRoot, split: str) -> list[tuple[str, int]]:
    """The split's (task, repeat_idx) pairs: the splits file's order, or every annotation."""
    if root.splits_file is not None:
        return read_splits(root.splits_file, [split])[split]
    from stages.alfred.reader import load_trajectory

    out = []
    for task in split_tasks(root, split):
        traj = load_trajectory(root.traj_path(split, task), split, task)
        out += [(task, a.repeat_idx) for a in traj.annotations]
    return out


def builder_milestones(spec: RunSpec) -> BuilderMilestones:
    """The builder's milestones a passive or proactive run reads (its --milestones file)."""
    if spec.milestones is None:
        raise MtrackError(f"--milestones: tracker '{spec.tracker}' needs the builder's milestones")
    return BuilderMilestones(spec.milestones, spec.split)


# --- one worker's state ---------------------------------------------------------------------

class Worker:
    """What one process builds once: grounder, milestones, perception, agent."""

    def __init__(self, spec: RunSpec):
        self.spec = spec
        self.root = locate(spec.alfred)
        self._traj: tuple[str, Any] | None = None
        self._grounder = None
        # The checker grounds builder targets; the perturbed agent asks which wrong object is
        # most alike (WordNet too). Either loads WordNet on first use only.
        self.grounder = self._get_grounder() if uses_builder(spec.tracker) else None
        self.milestones = None
        if uses_builder(spec.tracker):
            self.milestones = builder_milestones(spec)
        self.detector = make_perception(spec)
        self.oracle_sides = None  # what a panoramic agent sees at the other headings (see _panorama)
        self.frames_detected = 0  # frames perception actually ran on (see _LazyDetections)
        self.views: OrderedDict[tuple, list] = OrderedDict()  # this episode's recent views (see perceive)
        self.agent = make_agent(spec.agent, spec.agents, self._similarity, spec.checkpoint)
        self.binary_head = _binary_head(spec) if reads_state(spec.tracker) else None

    def _get_grounder(self):
        if self._grounder is None:
            from stages.track.grounding import Grounder

            self._grounder = Grounder(self.spec.track.wup_threshold)
        return self._grounder

    def _similarity(self, a: str, b: str) -> float:
        from stages.track.grounding import split_label

        return self._get_grounder().similarity(" ".join(split_label(a)), b)

    def perceive(self, sim) -> list:
        """Detections of the current view. The view is a function of the pose while the scene is
        unchanged (``views`` is emptied whenever an interaction changes it), so a view seen again
        (an agent turning on the spot, walking into a wall) reuses its detections."""
        p = sim.pose
        key = (p.x, p.z, p.rotation, p.horizon)
        if key in self.views:
            self.views.move_to_end(key)
            return self.views[key]
        frame = sim.render()
        truth = _ReachableView(sim) if self.spec.perception == "oracle" else sim
        self.frames_detected += 1
        dets = self.detector.predict([frame.rgb], [truth])[0]
        if VIEW_CACHE > 0:
            self.views[key] = dets
            if len(self.views) > VIEW_CACHE:
                self.views.popitem(last=False)
        return dets

    def episode(self, task: str, repeat_idx: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
        """Run one episode; exceptions become a crashed row (with the steps taken so far)."""
        spec = self.spec
        rows: list[dict[str, Any]] = []
        ep: dict[str, Any] = {
            "run": spec.run, "split": spec.split, "task": task, "repeat_idx": repeat_idx, "task_type": "",
            "agent": spec.agent, "tracker": spec.tracker, "perception": spec.perception, "success": False,
            "gc_met": 0, "gc_total": 0, "expert_length": 0, "steps": 0, "failed_actions": 0, "plw_sr": 0.0,
            "plw_gc": 0.0, "subtasks_total": 0, "subtasks_completed": 0, "crashed": False, "error": "",
            "injected": [],
        }
        try:
            # The task's own length and goal conditions come first: an episode that crashes later
            # still counts as a failure of that length on those conditions in every metric.
            traj = self.trajectory(task)
            ep.update(task_type=traj.task_type, expert_length=traj.expert_length,
                      gc_total=goal_total(traj.task_type, traj.pddl), subtasks_total=len(traj.real_subgoals))
            self._run(task, repeat_idx, ep, rows)
        except Exception as exc:  # a crash is a result: record it and go on
            ep["crashed"] = True
            ep["success"] = False
            ep["error"] = f"{type(exc).__name__}: {exc} | " + traceback.format_exc(limit=3).replace("\n", " ")[-400:]
        return ep, rows

    def trajectory(self, task: str):
        """The task's trajectory, read once for the annotations of a task that follow each other."""
        from stages.alfred.reader import load_trajectory

        if self._traj is None or self._traj[0] != task:
            self._traj = (task, load_trajectory(self.root.traj_path(self.spec.split, task), self.spec.split, task))
        return self._traj[1]

    def _run(self, task: str, repeat_idx: int, ep: dict[str, Any], rows: list[dict[str, Any]]) -> None:
        from stages.world import Simulator, load_alfred_scene
        from stages.world.goals import final_score

        spec, p = self.spec, self.spec.world
        traj = self.trajectory(task)
        ann = traj.annotation(repeat_idx)
        sim = Simulator(load_alfred_scene(traj, self.root.root), width=p.width, height=p.height, fov=p.fov,
                        max_steps=p.max_steps, max_fails=p.max_fails, visibility_distance=p.visibility_distance)
        n_steps = len(ann.high_descs)
        if spec.tracker == "gt":
            types = sorted({o.object_type for o in sim.scene.objects.values()})
            per_step = plan_targets(traj, types)
        elif uses_builder(spec.tracker):
            per_step = self.milestones.get(task, repeat_idx, n_steps)
        else:
            per_step = [[] for _ in range(n_steps)]
        per_step = (list(per_step) + [[] for _ in range(n_steps)])[:n_steps]
        checker = MilestoneChecker(spec.track, self.grounder) if checks(spec.tracker) else None
        if self.binary_head is not None:
            from stages.track.binary import BinaryTracker

            tracker = BinaryTracker(self.binary_head, ann.task_desc, ann.high_descs, spec.track.binary_threshold)
        else:
            tracker = Tracker(spec.tracker, checker, segments(per_step), ann.task_desc, ann.high_descs,
                              top_n=spec.track.top_n, skip_after_fails=spec.track.skip_after_fails,
                              settle_interactions=spec.track.settle_interactions)
        monitor = PlanMonitor(traj)
        agent = self.agent
        agent.reset(Task(task, repeat_idx, ann.task_desc, traj, world=sim))
        # Each frame is perceived at most once, and only if the tracker or checker reads it.
        self.views.clear()
        # A learned agent sees the frame and its detections under every tracker mode.
        sees = tracker.tracking or spec.learned
        dets = _LazyDetections(self, sim) if sees else []
        obs = self._observe(sim, dets, Observation(rgb=None, t=0))
        t = 0
        agent_steps = 0
        while not sim.done:
            cands = agent.act(obs, tracker.instruction())
            if self.binary_head is not None:
                tracker.see(agent.state())
            choice = tracker.choose(cands, dets)
            c = choice.candidate
            milestone = tracker.milestone()
            if tracker.tracking and is_interaction(c.action):
                dets.resolve()  # the checker matches the mask on this frame, which the step replaces
            replay = replay_fields(tracker, choice, cands, n_steps, dets.resolved if sees else None)
            res = sim.step(c.action, mask=c.mask if is_interaction(c.action) else None)
            if c.action != STOP:
                agent_steps += 1
            if res.success and is_interaction(c.action):
                self.views.clear()  # the scene changed: every view may look different now
            after = _LazyDetections(self, sim) if sees and not sim.done else []
            verdict = tracker.after(c, res.success, dets, after) if c.action != STOP else "stop"
            monitor.update(sim, c.action, res.success, res.object_id)
            target, nxt = monitor.target(), monitor.next_target()
            pose = sim.pose
            rows.append({
                "run": spec.run, "task": task, "repeat_idx": repeat_idx, "t": t,
                "subtask": min(monitor.k, monitor.n - 1), "action": c.action, "object_id": res.object_id,
                "success": bool(res.success), "error": res.error, "rank": choice.rank if choice.rank is not None else -1,
                "rejected": choice.rejected, "milestone": milestone, "verdict": verdict,
                "agent_x": float(pose.x), "agent_z": float(pose.z), "rotation": int(pose.rotation),
                "horizon": int(pose.horizon), "target_distance": monitor.distance(sim, target),
                "target_reachable": monitor.reachable(sim, target),
                "next_target_distance": monitor.distance(sim, nxt), **replay,
            })
            t += 1
            dets = after
            obs = Observation(rgb=None, t=t, last_action=c.action, last_success=bool(res.success),
                              last_error=res.error, last_rank=choice.rank, detections=dets or None)
            if not sim.done:
                obs = self._observe(sim, dets, obs)
        score = final_score(sim, traj, agent_steps)
        ep.update(success=bool(score.success), gc_met=score.gc_met, gc_total=score.gc_total, steps=agent_steps,
                  failed_actions=int(sim.state.failures), plw_sr=float(score.plw_sr), plw_gc=float(score.plw_gc),
                  subtasks_completed=int(monitor.completed if not score.success else monitor.n),
                  injected=list(getattr(agent, "injected", [])))


    def _observe(self, sim, dets, obs: Observation) -> Observation:
        """Hand a learned agent its frame, its detections and (panoramic agents) the other headings."""
        if not self.spec.learned:
            return obs
        obs.rgb = sim.render().rgb
        obs.detections = dets
        if getattr(self.agent, "panorama", False):
            from stages.agents.learned.observe import detector_seen, oracle_seen, panorama

            see = oracle_seen if self.spec.perception == "oracle" else detector_seen(self.perceive)
            obs.panorama = panorama(sim, see)
        return obs


class _LazyDetections(Sequence):
    """One frame's detections, computed on first read: in an interaction subtask the checker
    reads no frame while the agent walks, so the detector need not run there. Reading it after
    the simulator moved on is a bug (the detections would be of another frame)."""

    def __init__(self, worker: Worker, sim):
        self._worker, self._sim, self._t = worker, sim, sim.state.steps
        self._dets: list | None = None

    @property
    def resolved(self) -> list | None:
        """The detections if something has read them, else None (reading this runs nothing)."""
        return self._dets

    def resolve(self) -> list:
        if self._dets is None:
            if self._sim.state.steps != self._t:
                raise RuntimeError(f"detections of step {self._t} read at step {self._sim.state.steps}")
            self._dets = self._worker.perceive(self._sim)
        return self._dets

    def __getitem__(self, i):
        return self.resolve()[i]

    def __len__(self) -> int:
        return len(self.resolve())

    def __bool__(self) -> bool:
        return True  # not "no detections": truth-testing must not run the detector


class _ReachableView:
    """The simulator as the oracle sees it, limited to objects within reach: the checker grounds
    only reachable detections, so the oracle need not cut masks for the rest (most of a frame)."""

    def __init__(self, sim):
        self._sim = sim

    def visible_objects(self):
        return [v for v in self._sim.visible_objects() if v.reachable]

    def object_mask(self, object_id: str):
        return self._sim.object_mask(object_id)


def _binary_head(spec: RunSpec):
    """Tracker binary's head: binary.pt beside the agent checkpoint, fitted on that very model.pt."""
    from stages.agents.learned.binary import load_head

    return load_head(spec.checkpoint, spec.checkpoint_digest)


def make_perception(spec: RunSpec):
    """The oracle (ground truth from the renderer) or the trained detector, checked against the data."""
    if not tracks(spec.tracker) and not spec.learned:
        return None  # a scripted baseline checks nothing, so it perceives nothing on the tracker's behalf
    if spec.perception == "oracle":
        from stages.detect import OracleDetector

        return OracleDetector()
    from stages.detect import DetectorPredictor
    from stages.detect.checkpoint import load_model

    path = spec.evaluate.detector_checkpoint
    if spec.detector is None:
        raise ValueError("RunSpec.detector: perception 'detector' needs the inference settings (detector_fields)")
    try:
        model, classes, _ = load_model(path, spec.evaluate.device)
        pred = DetectorPredictor.with_settings(model, classes, spec.detector, spec.evaluate.device)
    except ValueError as exc:
        raise MtrackError(f"{path}: checkpoint does not match the detector ({exc})") from exc
    except MtrackError as exc:
        # torch's load errors run over several lines: the CLI's error is one line.
        text = " ".join(str(exc).split())
        raise MtrackError(text if len(text) <= 300 else text[:297] + "...") from exc
    _check_detector_classes(path, pred.classes, spec)
    return pred


def scene_classes(traj, alfred_root) -> set[str]:
    """The classes a detection can carry in ``traj``'s episode: the world's objects, plus slices."""
    from stages.world import load_alfred_scene

    objects = load_alfred_scene(traj, alfred_root).objects.values()
    return {o.object_type for o in objects} | {f"{o.object_type}Sliced" for o in objects if o.sliceable}


def _check_detector_classes(path: str, classes: Sequence[str], spec: RunSpec) -> None:
    """The detector must know the object classes the world shows in the split's scenes (not every
    type a floor plan's layout lists: a Lamp or Blinds that no trajectory places is never rendered)."""
    root = locate(spec.alfred)
    from stages.alfred.reader import load_trajectory

    by_plan: dict[str, Any] = {}
    types: set[str] = set()
    for task in split_tasks(root, spec.split)[:400]:
        traj = load_trajectory(root.traj_path(spec.split, task), spec.split, task)
        by_plan.setdefault(traj.scene.floor_plan, traj)
        types |= {o.object_type for o in traj.scene.object_poses}
    for traj in by_plan.values():
        # Slices appear only once something is cut: a detector without them can still ground the rest.
        types |= {t for t in scene_classes(traj, root.root) if not t.endswith("Sliced")}
    unknown = sorted(types - set(classes[1:]))
    if unknown:
        raise MtrackError(
            f"{path}: field 'classes' does not match split '{spec.split}': the checkpoint lacks "
            f"{len(unknown)} of its object classes ({', '.join(unknown[:8])}{', ...' if len(unknown) > 8 else ''})"
        )


# --- parallel units of work -------------------------------------------------------------------

class Units:
    """One worker process's evaluation: its Worker built once, then a unit of episodes per call
    (the state a backend builds in each of its workers, see stages.backends)."""

    def __init__(self, spec: RunSpec):
        set_threads(1)  # workers are processes: one thread each
        self.worker = Worker(spec)

    def __call__(self, unit: list[tuple[int, str, int]]) -> tuple[list[dict], list[dict]]:
        eps, steps = [], []
        for _, task, r in unit:
            ep, rows = self.worker.episode(task, r)
            eps.append(ep)
            steps.extend(rows)
        return eps, steps


def _write_part(parts: Path, unit: list[tuple[int, str, int]], eps: list[dict], steps: list[dict],
                spec: RunSpec) -> None:
    # Named by the episodes it holds, not only by their place: a run resumed with another selection
    # (a sample, then the whole split) numbers its episodes otherwise, and a name taken from the
    # place alone would overwrite a finished part with other episodes.
    held = hashlib.sha256("\n".join(f"{t}:{r}" for _, t, r in unit).encode()).hexdigest()[:10]
    stem = f"part_{unit[0][0]:05d}_{len(unit):03d}_{held}"
    # Steps first: a part counts as done only once its episodes file exists.
    write_table(_steps_frame(steps), parts / f"{stem}.steps.parquet", STEPS, params=spec)
    write_table(pd.DataFrame(eps, columns=list(EPISODES.columns)), parts / f"{stem}.episodes.parquet", EPISODES,
                params=spec)


def _steps_frame(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=list(STEPS.columns))
    return df


def _done_parts(parts: Path) -> Iterator[tuple[Path, Path]]:
    for f in sorted(parts.glob("part_*.episodes.parquet")):
        s = f.with_name(f.name.replace(".episodes.", ".steps."))
        if s.exists():
            yield f, s


@dataclass
class RunResult:
    out_dir: Path
    episodes: pd.DataFrame
    metrics: dict[str, Any]
    resumed: int


def select(episodes: Sequence[tuple[str, int]], limit: int | None = None,
           sample: int | None = None) -> list[tuple[str, int]]:
    """The first ``limit`` episodes, or ``sample`` of them spread evenly over the split."""
    eps = list(episodes)
    if sample is not None and 0 < sample < len(eps):
        step = len(eps) / sample
        eps = [eps[int(i * step)] for i in range(sample)]
    if limit is not None:
        eps = eps[:limit]
    return eps


def check_inputs(spec: RunSpec, root: AlfredRoot, episodes: Sequence[tuple[str, int]]) -> None:
    """Fail on inputs that do not belong together here, in the parent, before the first episode:
    otherwise every episode crashes alike and the run holds nothing but crashes."""
    missing = [t for t in dict.fromkeys(t for t, _ in episodes) if not root.traj_path(spec.split, t).is_file()]
    if missing:
        src = root.splits_file or root.split_dir(spec.split)
        raise MtrackError(
            f"{src}: {len(missing)} trajectories of split '{spec.split}' it names are not under {root.json_dir} "
            f"(first: {root.traj_path(spec.split, missing[0])})"
        )
    # A broken trajectory or layout is a broken input, not an agent's failure: refuse it here rather
    # than count its episodes as crashed (reading them all costs about 1.5 ms a trajectory).
    from stages.alfred.reader import load_trajectory
    from stages.world.reconstruct import check_layouts

    n_anns: dict[str, int] = {}
    floor_plans: set[str] = set()
    for task in dict.fromkeys(t for t, _ in episodes):
        traj = load_trajectory(root.traj_path(spec.split, task), spec.split, task)
        n_anns[task] = len(traj.annotations)
        floor_plans.add(traj.scene.floor_plan)
    for task, r in episodes:
        if not 0 <= r < n_anns[task]:
            raise MtrackError(f"{root.splits_file}: split '{spec.split}' asks for repeat_idx {r} of {task}, which has "
                              f"{n_anns[task]} annotations")
    if root.layouts_dir is None:
        raise MtrackError(f"{root.root}: no layouts/ directory (the scenes are built from it)")
    for fp in sorted(floor_plans):
        check_layouts(root.layouts_dir, fp)
    if uses_builder(spec.tracker):
        builder_milestones(spec).check_covers(episodes, spec.split)
    if (tracks(spec.tracker) or spec.learned) and spec.perception == "detector":
        make_perception(spec)
    if spec.learned:
        make_agent(spec.agent, spec.agents, checkpoint=spec.checkpoint)  # an unreadable or foreign checkpoint fails here
    if reads_state(spec.tracker):
        _binary_head(spec)


def read_run_info(info: Path) -> dict[str, Any]:
    """A run folder's run.json, or one error line naming it."""
    try:
        doc = json.loads(info.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MtrackError(f"{info}: not a readable run.json ({exc}); pass --run NAME for a new folder") from exc
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict):
        raise MtrackError(f"{info}: field 'spec' is missing: not a run.json written by mtrack evaluate")
    return doc


def discard_run(out_dir: Path, run_name: str) -> None:
    """Delete ``out_dir`` for ``--fresh``, only if its run.json is run ``run_name``'s own.

    Anything else (a file, a link, a folder without that run.json) is an error and nothing is deleted:
    ``--fresh`` must never remove a folder that mtrack did not write for this run.
    """
    if not out_dir.exists() and not out_dir.is_symlink():
        return
    if out_dir.is_symlink() or not out_dir.is_dir():
        kind = "a link" if out_dir.is_symlink() else "not a folder"
        raise MtrackError(f"{out_dir}: --fresh deletes only a run folder and this is {kind}; nothing was deleted")
    if not any(out_dir.iterdir()):
        out_dir.rmdir()
        return
    info = out_dir / RUN_INFO
    if not info.is_file():
        raise MtrackError(f"{out_dir}: holds no {RUN_INFO}, so it is not an evaluation run's folder; --fresh "
                          "deleted nothing (remove it yourself, or pass another --run)")
    owner = read_run_info(info)["spec"].get("run")
    if owner != run_name:
        raise MtrackError(f"{info}: field 'spec.run' is {owner!r}, not {run_name!r}: --fresh deleted nothing")
    shutil.rmtree(out_dir)


def run(spec: RunSpec, out_dir: str | os.PathLike, limit: int | None = None,
        sample: int | None = None, fresh: bool = False, backend: Backend | None = None,
        restart_changed: bool = False) -> RunResult:
    """Evaluate ``spec`` into ``out_dir`` (resuming finished parts, or discarding them when ``fresh``,
    or when ``restart_changed`` and the folder's run has other settings), then merge and score.
    ``backend`` runs the units (local processes by default); it is not part of the spec: any backend
    resumes any other's parts, and the artifacts do not say which ran them."""
    validate(spec.agent, spec.tracker, spec.perception)
    plain_name(spec.run, "--run")
    out = Path(out_dir)
    parts = out / "parts"
    for flag, value in (("--limit", limit), ("--sample", sample)):
        if value is not None and value < 1:
            raise MtrackError(f"{flag}: must be at least 1, got {value}")
    root = locate(spec.alfred)
    episodes = select(episode_list(root, spec.split), limit, sample)
    if not episodes:
        raise MtrackError(f"{root.root}: split '{spec.split}' has no episodes")
    check_inputs(spec, root, episodes)

    fp = spec.fingerprint()
    info = out / RUN_INFO
    earlier = info.exists() and not fresh
    old = read_run_info(info).get("fingerprint") if earlier else None
    # restart_changed: the same run name with other settings is a stale result of this run, not another's.
    if fresh or (restart_changed and earlier and old != fp):
        discard_run(out, spec.run)
    if info.exists():
        if old != fp:
            raise MtrackError(
                f"{info}: field 'fingerprint' is {old}, this run's settings give {fp}: the folder holds another "
                f"run's results (pass --fresh to discard them, or --run NAME for a new folder)"
            )
    else:
        out.mkdir(parents=True, exist_ok=True)
        with atomic_path(info, ".json") as tmp:
            tmp.write_text(json.dumps({"fingerprint": fp, "spec": asdict(spec)}, indent=2, default=str) + "\n")

    done: set[tuple[str, int]] = set()
    for f, _ in _done_parts(parts):
        d = read_table(f, EPISODES, columns=["task", "repeat_idx"])
        done |= {(str(a), int(b)) for a, b in zip(d["task"], d["repeat_idx"], strict=True)}
    todo = [(i, t, r) for i, (t, r) in enumerate(episodes) if (t, r) not in done]
    resumed = len(episodes) - len(todo)
    chunk = spec.evaluate.chunk
    units = [todo[i : i + chunk] for i in range(0, len(todo), chunk)]
    workers = min(spec.evaluate.workers, max(1, len(units)))
    if units:
        backend = backend or LocalBackend()
        with backend.open(Units, (spec,), workers) as results:
            for u, (eps, steps) in track(results(units), f"evaluate {spec.run}", total=len(units)):
                _write_part(parts, u, eps, steps, spec)
    return merge(spec, out, episodes, resumed)


def merge(spec: RunSpec, out: Path, episodes: Sequence[tuple[str, int]], resumed: int = 0) -> RunResult:
    """Join the parts for ``episodes`` into the run's three artifacts."""
    want = {(t, int(r)): i for i, (t, r) in enumerate(episodes)}
    ep_frames, st_frames = [], []
    for f, s in _done_parts(out / "parts"):
        e = read_table(f, EPISODES)
        # Row masks as arrays: an empty Python list would select no columns instead of no rows.
        keep = np.array([(str(a), int(b)) in want for a, b in zip(e["task"], e["repeat_idx"], strict=True)], bool)
        e = e[keep]
        if e.empty:
            continue
        st = read_table(s, STEPS)
        keys = set(zip(e["task"], e["repeat_idx"].astype(int), strict=True))
        st = st[np.array([(a, int(b)) in keys for a, b in zip(st["task"], st["repeat_idx"], strict=True)], bool)]
        ep_frames.append(e)
        st_frames.append(st)
    eps = pd.concat(ep_frames, ignore_index=True) if ep_frames else pd.DataFrame(columns=list(EPISODES.columns))
    eps = eps.drop_duplicates(["task", "repeat_idx"], keep="last")
    eps["order"] = [want[(t, int(r))] for t, r in zip(eps["task"], eps["repeat_idx"], strict=True)]
    eps = eps.sort_values("order").drop(columns="order").reset_index(drop=True)
    steps = pd.concat(st_frames, ignore_index=True) if st_frames else _steps_frame([])
    steps = steps.drop_duplicates(["task", "repeat_idx", "t"], keep="last")
    inputs = [spec.alfred] + ([spec.milestones] if spec.milestones else [])
    metrics = {"run": spec.run, **summarise(eps, spec.evaluate)}
    # All three or none, metrics.json last: a reader that finds metrics.json finds the other two of
    # the same merge. The episodes table holds the figures the metrics count, so its readers agree.
    with atomic_paths([out / "episodes.parquet", out / "steps.parquet", out / "metrics.json"]) as (te, ts, tm):
        write_table(impute_unread(eps)[0], te, EPISODES, params=spec, inputs=inputs)
        write_table(steps.reset_index(drop=True), ts, STEPS, params=spec, inputs=inputs)
        write_json(metrics, tm, METRICS)
    return RunResult(out, eps, metrics, resumed)
