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
from dataclasses import dataclass

import numpy as np
import torch

from stages.actions import is_interaction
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
                          ann.high_descs, top_n=track.top_n, skip_after_fails=track.skip_after_fails)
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
            return r.success if success(ep) else -r.success
        if is_interaction(action):
            want, want_type = expected
            right = res.success and action == want and object_type == want_type
            return (r.interaction if right else -r.interaction) + (r.visibility if reachable_before else -r.visibility)
        d_after = m.distance(sim, target_before)
        if math.isnan(d_before) or math.isnan(d_after):
            return 0.0
        return r.progress if d_after < d_before - 1e-6 else -r.progress

    def run(self, episodes: list[Episode], max_steps: int, greedy: bool = False):
        """Roll the episodes out for up to ``max_steps`` each. Returns per-step tensors (B, T):
        log_probs, entropy, values, rewards, valid, and the bootstrap values (B,)."""
        b = len(episodes)
        state = None
        logps, ents, vals, rews, valid = [], [], [], [], []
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
            logits = out.action_logits.clone()
            no_objects = torch.tensor([len(o[1]) == 0 if o is not None else True for o in obs])
            inter = torch.tensor(INTERACTION_INDICES)
            logits[no_objects.nonzero().squeeze(1)[:, None], inter[None, :]] = float("-inf")
            for i, ep in enumerate(episodes):  # as the agent at test time: a failed move is not repeated
                if active[i] and not ep.ok and ep.prev != NO_ACTION and ep.prev not in INTERACTION_INDICES:
                    logits[i, ep.prev] = float("-inf")
            pa = torch.distributions.Categorical(logits=logits)
            a = pa.probs.argmax(-1) if greedy else pa.sample()
            logp, ent = pa.log_prob(a), pa.entropy()
            step_r = torch.zeros(b)
            for i, ep in enumerate(episodes):
                if not active[i]:
                    continue
                ai = int(a[i])
                name = POLICY_ACTIONS[ai]
                mask, otype = None, None
                if is_interaction(name):
                    j = INTERACTION_INDICES.index(ai)
                    po = torch.distributions.Categorical(logits=out.object_logits[i, j, : len(obs[i][1])])
                    k = int(po.probs.argmax()) if greedy else int(po.sample())
                    logp = logp.clone()
                    logp[i] = logp[i] + po.log_prob(torch.tensor(k))
                    det = obs[i][1][k]
                    mask = np.asarray(det.mask, bool)
                target = ep.monitor.target()
                d_before = ep.monitor.distance(ep.sim, target)
                reachable = ep.monitor.reachable(ep.sim, target) if is_interaction(name) else False
                expected = ep.expected()
                dets_before = obs[i][3]
                res = ep.sim.step(name, mask=mask)
                if res.object_id and res.object_id in ep.sim.scene.objects:
                    otype = ep.sim.scene.objects[res.object_id].object_type
                step_r[i] = self.reward(ep, name, target, d_before, reachable, expected, res, otype)
                ep.monitor.update(ep.sim, name, res.success, res.object_id)
                if ep.tracker.tracking and name != "Stop" and not ep.sim.done:
                    from stages.agents.protocol import Candidate

                    ep.seen_now = oracle_perceive(ep.sim)
                    ep.tracker.after(Candidate(name, mask), bool(res.success), dets_before, ep.seen_now)
                ep.prev, ep.ok = ai, bool(res.success)
                ep.steps += 1
                ep.ret += float(step_r[i])
                ep.done = ep.sim.done
            logps.append(logp)
            ents.append(ent)
            vals.append(out.value)
            rews.append(step_r)
            valid.append(torch.tensor(active))
        with torch.no_grad():
            boot = torch.zeros(b)
            live = [i for i, ep in enumerate(episodes) if not ep.done]
            if live and state is not None:
                obs = [self.observe(episodes[i]) for i in live]
                lang, lmask = self.language([o[2] for o in obs])
                sub = tuple(s[live] for s in state)
                boot[live] = self.model.step(sub, lang, lmask, view_tensors([o[0] for o in obs], self.panorama)).value
        stack = lambda xs: torch.stack(xs, 1) if xs else torch.zeros(b, 0)  # noqa: E731
        return stack(logps), stack(ents), stack(vals), stack(rews), stack(valid).bool(), boot


def success(ep: Episode) -> bool:
    """Would the episode succeed if it ended now (stages.world.goals' rule, the runner's and the env's)?"""
    from stages.world.goals import episode_success, goal_conditions

    return episode_success(*goal_conditions(ep.sim, ep.traj.task_type, ep.traj.pddl))


__all__ = ["Episode", "Roller", "make_episode", "success"]
