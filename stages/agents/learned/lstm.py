"""LSTM-L: ALFRED's CNN-LSTM decoder as M-Track's supplement describes it, sized for a CPU.

Per step, soft attention conditioned on h(t-1) over the fed instruction's BERT tokens and over
the current view's object features, a scene feature of the whole frame and the previous action
go into an LSTM cell; an action head over ALFRED's 12 actions plus Stop and a pointer over the
objects for interactions (the mask is the chosen detection's) read the new state.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from stages.agents.learned.modules import (
    N_ACTIONS,
    ActionEncoder,
    ClassWords,
    ObjectEncoder,
    PointerHead,
    SceneEncoder,
    StepOutput,
    masked_attention,
    mlp_head,
)


@dataclass
class LSTMConfig:
    n_classes: int
    lang_dim: int = 384  # the sentence encoder's width
    max_objects: int = 20
    frame_size: int = 32
    d: int = 256  # attention / feature width
    hidden: int = 512  # LSTM state
    class_dim: int = 64
    dropout: float = 0.3

    def to_dict(self) -> dict:
        return asdict(self)


class LSTMPolicy(nn.Module):
    kind = "lstm"
    panorama = False

    def __init__(self, cfg: LSTMConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.d
        self.lang = nn.Linear(cfg.lang_dim, d)
        self.class_words = ClassWords(cfg.n_classes, cfg.lang_dim)
        self.objects = ObjectEncoder(cfg.n_classes, cfg.class_dim, d, cfg.dropout)
        self.scene = SceneEncoder(d)
        self.prev = ActionEncoder(d)
        self.q_lang = nn.Linear(cfg.hidden, d)
        self.q_obj = nn.Linear(cfg.hidden, d)
        self.cell = nn.LSTMCell(4 * d, cfg.hidden)
        self.drop = nn.Dropout(cfg.dropout)
        feat = cfg.hidden + 2 * d
        self.action_head = mlp_head(feat, d, N_ACTIONS, cfg.dropout)
        self.pointer = PointerHead(feat, d)
        self.critic = mlp_head(feat, d, 1, cfg.dropout)

    def init_state(self, lang: torch.Tensor, lang_mask: torch.Tensor) -> tuple:
        b = lang.size(0)
        z = lang.new_zeros(b, self.cfg.hidden)
        return (z, z.clone())

    def prepare(self, lang: torch.Tensor, lang_mask: torch.Tensor) -> dict[str, torch.Tensor]:
        """What a step computes from the fed instruction alone, for ``step`` to reuse while it is fed."""
        return {"words": self.lang(lang), "names": self.class_words.table(lang, lang_mask)}

    def step(self, state: tuple, lang: torch.Tensor, lang_mask: torch.Tensor, view: dict,
             words: torch.Tensor | None = None, names: torch.Tensor | None = None) -> StepOutput:
        # lang (B, L, lang_dim), lang_mask (B, L); view: classes (B, K), objects (B, K, F),
        # frame (B, 3, S, S), prev_action (B,), prev_success (B,); words: lang projected and
        # names: the class-match table (B, C), if known
        h, c = state
        words = self.lang(lang) if words is None else words  # (B, L, D)
        names = self.class_words.table(lang, lang_mask) if names is None else names  # (B, C)
        match = self.class_words.lookup(names, view["classes"])  # (B, K)
        objs = self.objects(view["classes"], view["objects"], match)  # (B, K, D)
        present = view["classes"] > 0  # (B, K)
        att_lang = masked_attention(self.q_lang(h), words, lang_mask)  # (B, D)
        att_obj = masked_attention(self.q_obj(h), objs, present)  # (B, D)
        scene = self.scene(view["frame"])  # (B, D)
        prev = self.prev(view["prev_action"], view["prev_success"])  # (B, D)
        x = self.drop(torch.cat([att_lang, att_obj, scene, prev], dim=-1))  # (B, 4D)
        h, c = self.cell(x, (h, c))  # (B, hidden)
        feat = torch.cat([self.drop(h), att_lang, att_obj], dim=-1)  # (B, hidden + 2D)
        return StepOutput(
            action_logits=self.action_head(feat),
            object_logits=self.pointer(feat, objs, present),
            value=self.critic(feat).squeeze(-1),
            state=(h, c),
            memory=h,
        )

    def unroll(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Teacher forcing over (B, T): action logits (B, T, A), object logits (B, T, I, K), values (B, T)."""
        from stages.agents.learned.dataset import fed_rows, view_at

        lang, lang_mask, idx = batch["lang"], batch["lang_mask"], batch["lang_idx"]
        words = self.lang(lang)  # (U, L, D): each distinct instruction projected once
        names = self.class_words.table(lang, lang_mask)  # (U, C)
        state = self.init_state(lang[idx[:, 0]], lang_mask[idx[:, 0]])
        acts, objs, vals = [], [], []
        for s, (step_lang, step_mask, step_words, step_names) in enumerate(fed_rows(idx, lang, lang_mask, words, names)):
            out = self.step(state, step_lang, step_mask, view_at(batch, s), step_words, step_names)
            state = out.state
            acts.append(out.action_logits)
            objs.append(out.object_logits)
            vals.append(out.value)
        return torch.stack(acts, 1), torch.stack(objs, 1), torch.stack(vals, 1)
