"""One step of each training phase: the teacher-forced imitation loss of a batch, and the A2C
loss of a batch of rollouts (Recurrent VLN-BERT's: -log pi (R - V) + 0.5 (R - V)^2 - 0.01 H)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch.nn import functional as F

from stages.agents.learned.dataset import IGNORE


@dataclass
class ImitationLoss:
    loss: torch.Tensor
    action: float  # mean action cross-entropy per valid step
    object: float  # mean object cross-entropy per interaction step with a target
    accuracy: float  # action accuracy
    steps: int


def _heads(unroll, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Teacher-forced logits beside their labels: actions (B*T, A) and (B*T,), and the pointer row of
    the expert's own interaction at the steps whose target a detection matches (N, K) and (N,)."""
    act, obj_all, _ = unroll(batch)  # (B, T, A), (B, T, I, K)
    b, t = batch["action"].shape
    obj = obj_all.gather(2, batch["inter"][:, :, None, None].expand(b, t, 1, obj_all.size(-1))).squeeze(2)
    has_obj = batch["object"] != IGNORE
    return act.flatten(0, 1), batch["action"].flatten(), obj[has_obj], batch["object"][has_obj]


def imitation_loss(model, batch: dict[str, torch.Tensor], object_weight: float) -> ImitationLoss:
    """Teacher forcing along the expert steps: action CE + object-selection CE (where a detection
    matches the expert's target)."""
    act, action, obj, target = _heads(model.unroll, batch)
    a_loss = F.cross_entropy(act, action, ignore_index=IGNORE)
    o_loss = F.cross_entropy(obj, target) if len(target) else act.new_zeros(())
    valid = batch["valid"].flatten()
    acc = (act.argmax(-1) == action)[valid].float().mean()
    return ImitationLoss(a_loss + object_weight * o_loss, a_loss.item(), o_loss.item(), acc.item(), int(valid.sum()))


@dataclass
class ImitationSums:
    """A share of a batch's imitation loss as sums, to be divided by the whole batch's counts."""

    action: torch.Tensor  # summed action cross-entropy
    object: torch.Tensor  # summed object cross-entropy
    steps: int  # action steps (the action term's divisor)
    targets: int  # object steps (the object term's divisor)
    correct: int  # steps whose argmax action is the expert's


def imitation_sums(unroll, batch: dict[str, torch.Tensor]) -> ImitationSums:
    """The imitation loss of a batch as sums: shares of one batch summed and divided by the whole
    batch's counts give the batch's mean loss (``imitation_loss``) up to float order."""
    act, action, obj, target = _heads(unroll, batch)
    a = F.cross_entropy(act, action, ignore_index=IGNORE, reduction="sum")
    o = F.cross_entropy(obj, target, reduction="sum") if len(target) else act.new_zeros(())
    keep = action != IGNORE
    return ImitationSums(a, o, int(keep.sum()), len(target), int((act.argmax(-1) == action)[keep].sum()))


def discounted_returns(rewards: torch.Tensor, values: torch.Tensor, valid: torch.Tensor, bootstrap: torch.Tensor,
                       gamma: float) -> torch.Tensor:
    """R_t = r_t + gamma R_{t+1}, from the critic's value after the last step (0 where the episode
    ended): rewards, valid (B, T); bootstrap (B,)."""
    b, t = rewards.shape
    ret = bootstrap.clone()
    out = torch.zeros_like(rewards)
    for s in reversed(range(t)):
        ret = torch.where(valid[:, s], rewards[:, s] + gamma * ret, ret)
        out[:, s] = ret
    return out


def a2c_loss(log_probs: torch.Tensor, entropy: torch.Tensor, values: torch.Tensor, returns: torch.Tensor,
             valid: torch.Tensor, value_weight: float, entropy_weight: float) -> tuple[torch.Tensor, dict]:
    """Advantage actor-critic over (B, T) rollouts, normalised by the valid steps."""
    adv = (returns - values).detach()
    n = valid.sum().clamp(min=1)
    policy = -(log_probs * adv)[valid].sum() / n
    value = 0.5 * ((returns - values) ** 2)[valid].sum() / n
    ent = entropy[valid].sum() / n
    loss = policy + value_weight * value - entropy_weight * ent
    return loss, {"policy": policy.item(), "value": value.item(), "entropy": ent.item()}
