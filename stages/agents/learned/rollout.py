"""A2C rollouts: learned policies act in the world, sampled, with the paper's rewards.

Episodes run side by side in lockstep; each holds its world, the plan monitor that knows the
current subtask (for the rewards only; the policy never sees it) and, with tracking on, the
tracker that decides the fed instruction exactly as at test time.

Rewards per action, for the current subtask's target (``RewardParams``): navigation +p if the
distance to the target fell, else -p; an interaction +i if it is the one the plan expects now
on an object of the right class, else -i, and +v if the target was in view within reach when
interacting, else -v; Stop +s if every goal condition is met, else -s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from stages.actions import TURN_ACTIONS, is_interaction
from stages.agents.learned.features import (
    INTERACTION_INDICES,
    NO_ACTION,
    POLICY_ACTIONS,
    StepInput,
    object_classes,
)
from stages.agents.learned.language import SentenceEncoder, instruction_tokens, pad_instructions
from stages.agents.learned.observe import oracle_perceive, oracle_seen, panorama, step_input
from stages.agents.learned.params import RewardParams
from stages.agents.learned.policy import InputSpec, view_tensors


@dataclass
class Episode:
    """One episode in the world for a learned policy in training."""

    task: str
    repeat_idx: int
    sim: object
    traj: object
    monitor: object
    tracker: object
    done: bool = False
    prev: int = NO_ACTION
    ok: bool = True
    steps: int = 0
    ret: float = 0.0
    # The tracker's after-action detections, reused as the next step's view (the world has not moved).
    seen_now: list | None = None

    def blocked(self) -> int:
        """The move not to repeat now (it just failed from this pose), or -1."""
        if not self.ok and self.prev != NO_ACTION and self.prev not in INTERACTION_INDICES:
            return self.prev
        return -1

    def expected(self) -> tuple[str | None, str | None]:
        """The interaction the plan expects now and the class of its object (None if unknown)."""
        m = self.monitor
        if m.k >= m.n:
            return None, None
        k = m.k + 1 if m.nav[m.k] else m.k
        if k >= m.n or not m.needs[k]:
            return None, None
        need = m.needs[k][0 if m.nav[m.k] else min(m.done_in_k, len(m.needs[k]) - 1)]
        return need.action, need.object_type


def make_episode(root, split: str, task: str, repeat_idx: int, world, track, tracking: bool,
                 milestones=None) -> Episode:
    """Build an episode's world, monitor and (tracking) a passive tracker on gt or builder milestones."""
    from stages.alfred.reader import load_trajectory
    from stages.evaluate.monitor import PlanMonitor
    from stages.track.checker import MilestoneChecker
    from stages.track.milestones import plan_targets, segments
    from stages.track.tracker import Tracker
    from stages.world import Simulator, load_alfred_scene

    traj = load_trajectory(root.traj_path(split, task), split, task)
    ann = traj.annotation(repeat_idx)
    sim = Simulator(load_alfred_scene(traj, root.root), width=world.width, height=world.height, fov=world.fov,
                    max_steps=world.max_steps, max_fails=world.max_fails,
                    visibility_distance=world.visibility_distance)
    n = len(ann.high_descs)
    if tracking:
        if milestones is None:
            types = sorted({o.object_type for o in sim.scene.objects.values()})
            per_step = plan_targets(traj, types)
            grounder = None
        else:
            per_step = milestones.get(task, repeat_idx, n)
            from stages.track.grounding import Grounder

            grounder = Grounder(track.wup_threshold)
        per_step = (list(per_step) + [[] for _ in range(n)])[:n]
        tracker = Tracker("passive", MilestoneChecker(track, grounder), segments(per_step), ann.task_desc,
                          ann.high_descs, top_n=track.top_n, skip_after_fails=track.skip_after_fails,
                          settle_interactions=track.settle_interactions)
    else:
        tracker = Tracker("none", None, [], ann.task_desc, ann.high_descs)
    return Episode(task, repeat_idx, sim, traj, PlanMonitor(traj), tracker)


class Roller:
    """Steps a batch of episodes with a policy: observe, sample, act, reward."""

    def __init__(self, model, spec: InputSpec, rewards: RewardParams, encoder: SentenceEncoder):
        self.model = model
        self.spec = spec
        self.rewards = rewards
        self.encoder = encoder
        self.class_index = {c: i for i, c in enumerate(object_classes())}
        self.panorama = bool(getattr(model, "panorama", False))

    def observe(self, ep: Episode) -> tuple[StepInput, list, tuple[str, ...], list]:
        sim = ep.sim
        dets = ep.seen_now if ep.seen_now is not None else oracle_perceive(sim)
        ep.seen_now = None
        side = panorama(sim, oracle_seen) if self.panorama else None
        s = self.spec
        x, table = step_input(sim.render().rgb, dets, side, ep.prev, ep.ok, self.class_index, s.max_objects,
                              s.side_objects, s.frame_size)
        ins = ep.tracker.instruction()
        return x, table.kept, (ins.goal, *ins.steps), dets

    def language(self, keys: list[tuple[str, ...]]) -> tuple[torch.Tensor, torch.Tensor]:
        toks = [instruction_tokens(self.encoder.encode(list(k)), self.spec.max_instruction_tokens) for k in keys]
        return pad_instructions(toks)

    def reward(self, ep: Episode, action: str, target_before: str | None, d_before: float,
               reachable_before: bool, expected: tuple[str | None, str | None], res, object_type: str | None) -> float:
        r = self.rewards
        sim, m = ep.sim, ep.monitor
        if action == "Stop":
            return r.success if success(ep) else -r.stop_penalty
        if is_interaction(action):
            want, want_type = expected
            right = res.success and action == want and object_type == want_type
            return (r.interaction if right else -r.interaction) + (r.visibility if reachable_before else -r.visibility)
        if math.isnan(d_before):
            return 0.0
        if action in TURN_ACTIONS:
            return r.turn
        d_after = m.distance(sim, target_before)
        if math.isnan(d_after):
            return 0.0
        return r.progress if d_after < d_before - 1e-6 else -r.progress

    @torch.no_grad()
    def collect(self, episodes: list[Episode], max_steps: int, seeds: list[int]) -> list[Trajectory]:
        """Roll the episodes out side by side for up to ``max_steps`` each, sampling with no grad (call
        it in eval mode: the replay must see the very distribution sampled). Episode i draws from its
        own generator seeded ``seeds[i]``, so what it does depends on its seed and the weights only,
        not on which worker ran it beside which others."""
        gens = [torch.Generator().manual_seed(int(s)) for s in seeds]
        trajs = [Trajectory(ep.task, ep.repeat_idx) for ep in episodes]
        state = None
        for _ in range(max_steps):
            active = [not ep.done for ep in episodes]
            if not any(active):
                break
            obs = [self.observe(ep) if a else None for ep, a in zip(episodes, active, strict=True)]
            filler = next(o for o in obs if o is not None)
            xs = [o[0] if o is not None else filler[0] for o in obs]
            lang, lmask = self.language([o[2] if o is not None else filler[2] for o in obs])
            if state is None:
                state = self.model.init_state(lang, lmask)
            out = self.model.step(state, lang, lmask, view_tensors(xs, self.panorama))
            state = out.state
            kept = [len(o[1]) if o is not None else 0 for o in obs]
            blocked = [ep.blocked() if a else -1 for ep, a in zip(episodes, active, strict=True)]
            logp_a = torch.log_softmax(mask_logits(out.action_logits, kept, blocked), dim=-1)
            for i, ep in enumerate(episodes):
                if not active[i]:
                    continue
                ai = int(torch.multinomial(logp_a[i].exp(), 1, generator=gens[i]))
                logp = float(logp_a[i, ai])
                name = POLICY_ACTIONS[ai]
                mask, otype, k = None, None, -1
                if is_interaction(name):
                    logp_o = torch.log_softmax(out.object_logits[i, INTERACTION_INDICES.index(ai), : kept[i]], dim=-1)
                    k = int(torch.multinomial(logp_o.exp(), 1, generator=gens[i]))
                    logp += float(logp_o[k])
                    mask = np.asarray(obs[i][1][k].mask, bool)
                target = ep.monitor.target()
                d_before = ep.monitor.distance(ep.sim, target)
                reachable = ep.monitor.reachable(ep.sim, target) if is_interaction(name) else False
                expected = ep.expected()
                dets_before = obs[i][3]
                res = ep.sim.step(name, mask=mask)
                if res.object_id and res.object_id in ep.sim.scene.objects:
                    otype = ep.sim.scene.objects[res.object_id].object_type
                r = self.reward(ep, name, target, d_before, reachable, expected, res, otype)
                ep.monitor.update(ep.sim, name, res.success, res.object_id)
                if ep.tracker.tracking and name != "Stop" and not ep.sim.done:
                    from stages.agents.protocol import Candidate

                    ep.seen_now = oracle_perceive(ep.sim)
                    ep.tracker.after(Candidate(name, mask), bool(res.success), dets_before, ep.seen_now)
                trajs[i].add(obs[i][0], obs[i][2], kept[i], blocked[i], ai, k, r, logp)
                ep.prev, ep.ok = ai, bool(res.success)
                ep.steps += 1
                ep.ret += r
                ep.done = ep.sim.done
        for t, ep in zip(trajs, episodes, strict=True):
            if not ep.done and t.actions:  # cut at max_steps: the learner bootstraps from the critic here
                x, _, key, _ = self.observe(ep)
                t.boot = (x, key)
            t.ret, t.success = ep.ret, success(ep)
        return trajs

    def replay(self, trajs: list[Trajectory]):
        """The model along the rollouts' own inputs, with grad, under the rollouts' masking: per-step
        tensors (B, T) log_probs (of the action and, for an interaction, its object), entropy,
        values, rewards, valid, and the bootstrap values (B,), no grad."""
        b = len(trajs)
        n = max((len(t.actions) for t in trajs), default=0)
        state = None
        logps, ents, vals, rews, valid = [], [], [], [], []
        for s in range(n):
            active = [s < len(t.actions) for t in trajs]
            f = trajs[active.index(True)]
            xs = [t.xs[s] if a else f.xs[s] for t, a in zip(trajs, active, strict=True)]
            lang, lmask = self.language([t.keys[s] if a else f.keys[s] for t, a in zip(trajs, active, strict=True)])
            if state is None:
                state = self.model.init_state(lang, lmask)
            out = self.model.step(state, lang, lmask, view_tensors(xs, self.panorama))
            state = out.state
            kept = [t.kept[s] if a else 0 for t, a in zip(trajs, active, strict=True)]
            blocked = [t.blocked[s] if a else -1 for t, a in zip(trajs, active, strict=True)]
            pa = torch.distributions.Categorical(logits=mask_logits(out.action_logits, kept, blocked))
            filler = pa.logits.argmax(-1)  # a row past its episode's end takes an unmasked action
            acts = torch.tensor([t.actions[s] if a else int(filler[i]) for i, (t, a) in
                                 enumerate(zip(trajs, active, strict=True))])
            objects = []
            for i, (t, a) in enumerate(zip(trajs, active, strict=True)):
                k = t.objects[s] if a else -1
                if k < 0:
                    objects.append(out.value.new_zeros(()))
                    continue
                row = out.object_logits[i, INTERACTION_INDICES.index(t.actions[s]), : t.kept[s]]
                objects.append(torch.log_softmax(row, dim=-1)[k])
            logps.append(pa.log_prob(acts) + torch.stack(objects))
            ents.append(pa.entropy())
            vals.append(out.value)
            rews.append(torch.tensor([t.rewards[s] if a else 0.0 for t, a in zip(trajs, active, strict=True)]))
            valid.append(torch.tensor(active))
        with torch.no_grad():
            boot = torch.zeros(b)
            live = [i for i, t in enumerate(trajs) if t.boot is not None]
            if live and state is not None:
                lang, lmask = self.language([trajs[i].boot[1] for i in live])
                sub = tuple(s[live] for s in state)
                xs = [trajs[i].boot[0] for i in live]
                boot[live] = self.model.step(sub, lang, lmask, view_tensors(xs, self.panorama)).value
        stack = lambda xs: torch.stack(xs, 1) if xs else torch.zeros(b, 0)  # noqa: E731
        return stack(logps), stack(ents), stack(vals), stack(rews), stack(valid).bool(), boot


def mask_logits(logits: torch.Tensor, kept: list[int], blocked: list[int]) -> torch.Tensor:
    """The action logits (B, A) a rollout samples from: no interaction in a view without objects, and
    not the move that just failed (``blocked``, -1 for none), as the agent at test time."""
    out = logits.clone()
    empty = [i for i, k in enumerate(kept) if k == 0]
    if empty:
        out[torch.tensor(empty)[:, None], torch.tensor(INTERACTION_INDICES)[None, :]] = float("-inf")
    for i, a in enumerate(blocked):
        if a >= 0:
            out[i, a] = float("-inf")
    return out


@dataclass
class Trajectory:
    """What the learner needs of one rolled-out episode to replay it: per step the policy's input,
    the fed instruction, the masking (objects kept, the move blocked), the action and object chosen,
    the reward and the sampled log-prob (a check on the replay); the input after the last step where
    the episode was cut rather than ended (the critic's bootstrap)."""

    task: str
    repeat_idx: int
    xs: list[StepInput] = field(default_factory=list)
    keys: list[tuple[str, ...]] = field(default_factory=list)
    kept: list[int] = field(default_factory=list)
    blocked: list[int] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    objects: list[int] = field(default_factory=list)  # the detection row of an interaction, -1 otherwise
    rewards: list[float] = field(default_factory=list)
    logp: list[float] = field(default_factory=list)
    boot: tuple[StepInput, tuple[str, ...]] | None = None
    ret: float = 0.0
    success: bool = False

    def add(self, x: StepInput, key: tuple[str, ...], kept: int, blocked: int, action: int, obj: int,
            reward: float, logp: float) -> None:
        self.xs.append(x)
        self.keys.append(key)
        self.kept.append(kept)
        self.blocked.append(blocked)
        self.actions.append(action)
        self.objects.append(obj)
        self.rewards.append(reward)
        self.logp.append(logp)


class RolloutWorker:
    """A rollout worker's state (stages.backends): the world's root, a policy copy and the sentence
    encoder, built once. Per unit (some of an update's episodes, ``train.rollout_units``) it loads
    the learner's weights if they changed, builds the episodes and rolls them out with no grad."""

    def __init__(self, alfred: str, world, track, tracking: bool, milestones: str | None, kind: str,
                 config: dict, spec: InputSpec, rewards: RewardParams, threads: int):
        from stages.agents.learned.checkpoint import build_model
        from stages.alfred.reader import locate
        from stages.threads import set_threads

        set_threads(threads)
        self.root = locate(alfred)
        self.world, self.track, self.tracking = world, track, tracking
        self.milestones = None
        if milestones is not None:
            from stages.track.milestones import BuilderMilestones

            self.milestones = BuilderMilestones(milestones, "train")
        # Built without drawing from torch's global generator: a worker in the learner's process
        # must leave the learner's random stream (its dropout masks) as a worker elsewhere would.
        with torch.random.fork_rng(devices=[]):
            self.model = build_model(kind, config).eval()
            encoder = SentenceEncoder(spec.encoder, spec.max_sentence_tokens)
        self.roller = Roller(self.model, spec, rewards, encoder)
        self.version: object = None

    def __call__(self, unit: tuple[int, list[tuple[str, int, int]], int], shared: tuple[object, dict]
                 ) -> list[Trajectory]:
        _, items, max_steps = unit
        version, weights = shared
        if version != self.version:
            self.model.load_state_dict(weights)
            self.version = version
        eps = [make_episode(self.root, "train", task, rep, self.world, self.track, self.tracking, self.milestones)
               for task, rep, _ in items]
        return self.roller.collect(eps, max_steps, [seed for _, _, seed in items])


def success(ep: Episode) -> bool:
    """Would the episode succeed if it ended now (stages.world.goals' rule, the runner's and the env's)?"""
    from stages.world.goals import episode_success, goal_conditions

    return episode_success(*goal_conditions(ep.sim, ep.traj.task_type, ep.traj.pddl))


__all__ = ["Episode", "Roller", "RolloutWorker", "Trajectory", "make_episode", "mask_logits", "success"]
