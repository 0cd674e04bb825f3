"""Building blocks both learned agents share: object, scene and action encoders, attention, heads.

Small to large, nanoGPT-style; shapes in the comments (B batch, K objects, L language tokens,
A actions, I interaction actions, D model width).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from stages.agents.learned.features import INTERACTION_INDICES, NO_ACTION, OBJECT_FEATURES, POLICY_ACTIONS

N_ACTIONS = len(POLICY_ACTIONS)
N_INTERACTIONS = len(INTERACTION_INDICES)


@dataclass
class StepOutput:
    """What a policy step produces (before sampling or ranking)."""

    action_logits: torch.Tensor  # (B, A)
    object_logits: torch.Tensor  # (B, I, K): which object each interaction acts on; -inf on padding
    value: torch.Tensor  # (B,) the critic's estimate of the return
    state: tuple  # the recurrent state to feed back
    memory: torch.Tensor  # (B, S) the agent's state vector (Agent.state(), the binary baseline's input)


def class_phrase(name: str) -> str:
    """A class label as words: ``ButterKnife`` -> ``butter knife`` (padding -> empty)."""
    return "" if name.startswith("<") else re.sub(r"(?<=[a-z])(?=[A-Z])", " ", name).lower()


class ClassWords(nn.Module):
    """How well each detection's class name matches a word of the fed instruction: the cosine of
    the class name's frozen sentence features with the best-matching token. The names' features
    are a buffer filled once from the sentence encoder (``fill``) and saved with the model, so a
    policy starts out knowing which detections the sentence talks about."""

    def __init__(self, n_classes: int, lang_dim: int):
        super().__init__()
        self.register_buffer("names", torch.zeros(n_classes, lang_dim))

    def fill(self, encoder, classes: tuple[str, ...]) -> None:
        feats = encoder.encode([class_phrase(c) or "[PAD]" for c in classes])  # (T_i, Dl), [CLS] .. [SEP]
        rows = [torch.from_numpy(f[1:-1] if len(f) > 2 else f).float().mean(0) for f in feats]
        with torch.no_grad():
            self.names.copy_(F.normalize(torch.stack(rows), dim=-1))
            self.names[0].zero_()  # padding matches nothing

    def table(self, lang: torch.Tensor, lang_mask: torch.Tensor) -> torch.Tensor:
        """Every class against each instruction: lang (U, L, Dl), lang_mask (U, L) -> (U, C) in [-1, 1]."""
        sim = torch.einsum("cd,uld->ucl", self.names, F.normalize(lang, dim=-1))
        return sim.masked_fill(~lang_mask.unsqueeze(1), -1.0).amax(-1)

    @staticmethod
    def lookup(table: torch.Tensor, classes: torch.Tensor) -> torch.Tensor:
        """table (B, C) of each row's instruction, classes (B, ..., K) long -> (B, ..., K)."""
        return table.gather(1, classes.flatten(1)).view(classes.shape)


class ObjectEncoder(nn.Module):
    """Class embedding + box/area/score/reachability and the class name's match with the
    instruction -> one D-vector per detection."""

    def __init__(self, n_classes: int, class_dim: int, d: int, dropout: float):
        super().__init__()
        self.cls = nn.Embedding(n_classes, class_dim, padding_idx=0)
        self.geo = nn.Linear(OBJECT_FEATURES + 1, class_dim)
        self.mlp = nn.Sequential(nn.Linear(2 * class_dim, d), nn.ReLU(), nn.Dropout(dropout), nn.Linear(d, d))

    def forward(self, classes: torch.Tensor, feats: torch.Tensor, match: torch.Tensor) -> torch.Tensor:
        # classes (..., K) long, feats (..., K, F), match (..., K) -> (..., K, D)
        geo = torch.cat([feats, match.unsqueeze(-1)], dim=-1)
        return self.mlp(torch.cat([self.cls(classes), F.relu(self.geo(geo))], dim=-1))


class SceneEncoder(nn.Module):
    """A small CNN over the frame's thumbnail, trained with the policy: (B, 3, S, S) uint8 -> (B, D)."""

    def __init__(self, d: int, channels: tuple[int, ...] = (16, 32, 64)):
        super().__init__()
        layers, c_in = [], 3
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.ReLU()]
            c_in = c
        self.conv = nn.Sequential(*layers)
        self.out = nn.Linear(c_in, d)

    def forward(self, frame: torch.Tensor) -> torch.Tensor:
        x = frame.float() / 127.5 - 1.0
        return self.out(self.conv(x).mean(dim=(2, 3)))


class ActionEncoder(nn.Module):
    """The previous action (NO_ACTION at t = 0) and whether it succeeded -> (B, D)."""

    def __init__(self, d: int):
        super().__init__()
        self.emb = nn.Embedding(NO_ACTION + 1, d)
        self.ok = nn.Linear(1, d, bias=False)

    def forward(self, prev_action: torch.Tensor, prev_success: torch.Tensor) -> torch.Tensor:
        return self.emb(prev_action) + self.ok(prev_success.float().unsqueeze(-1))


def masked_attention(query: torch.Tensor, keys: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Dot-product soft attention: query (B, D), keys (B, N, D), mask (B, N) -> (B, D); all-masked -> 0."""
    scores = torch.einsum("bd,bnd->bn", query, keys) / keys.size(-1) ** 0.5
    scores = scores.masked_fill(~mask, float("-inf"))
    weights = torch.softmax(scores, dim=-1).nan_to_num(0.0)
    return torch.einsum("bn,bnd->bd", weights, keys)


class PointerHead(nn.Module):
    """p(object | interaction): one query per interaction action against the objects: (B, I, K)."""

    def __init__(self, d_query: int, d: int):
        super().__init__()
        self.q = nn.Linear(d_query, d)
        self.per_action = nn.Parameter(torch.zeros(N_INTERACTIONS, d))

    def forward(self, feat: torch.Tensor, objects: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
        q = self.q(feat).unsqueeze(1) + self.per_action  # (B, I, D)
        logits = torch.einsum("bid,bkd->bik", q, objects) / objects.size(-1) ** 0.5
        return logits.masked_fill(~present.unsqueeze(1), float("-inf"))


def mlp_head(d_in: int, d_hidden: int, d_out: int, dropout: float) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, d_hidden), nn.ReLU(), nn.Dropout(dropout), nn.Linear(d_hidden, d_out))
