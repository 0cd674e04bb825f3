"""A learned policy behind the ``Agent`` protocol: observation in, ranked candidates out.

Candidates are (action, mask) pairs ranked by p(action) x p(object | action): navigation and Stop
carry no mask, each interaction is offered with the masks of the current view's detections, so
proactive checking walks a learned agent's top-N exactly as it walks the scripted agents'. The
agent reads the frame, the detections and the panorama its observation carries, and the
instruction; it never reads ``Task.world``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from stages.agents.learned.features import (
    ACTION_INDEX,
    INTERACTION_INDICES,
    NO_ACTION,
    POLICY_ACTIONS,
    StepInput,
    object_classes,
)
from stages.agents.learned.language import SentenceEncoder, instruction_tokens, pad_instructions
from stages.agents.learned.observe import step_input
from stages.agents.protocol import Candidate, Instruction, Observation, Task


@dataclass(frozen=True)
class InputSpec:
    """How observations are tabulated for a model (stored in its checkpoint)."""

    max_objects: int
    side_objects: int
    frame_size: int
    max_instruction_tokens: int
    encoder: str
    max_sentence_tokens: int


def view_tensors(xs: list[StepInput], panorama: bool) -> dict[str, torch.Tensor]:
    """A batch of step inputs as the model's view dict."""
    v = {
        "classes": torch.from_numpy(np.stack([x.classes for x in xs])),
        "objects": torch.from_numpy(np.stack([x.objects for x in xs])),
        "frame": torch.from_numpy(np.stack([x.frame for x in xs])),
        "prev_action": torch.tensor([x.prev_action for x in xs]),
        "prev_success": torch.tensor([x.prev_success for x in xs], dtype=torch.float32),
    }
    if panorama:
        v["side_classes"] = torch.from_numpy(np.stack([x.side_classes for x in xs]))
        v["side_objects"] = torch.from_numpy(np.stack([x.side_objects for x in xs]))
    return v


def rank_candidates(action_logits: torch.Tensor, object_logits: torch.Tensor, kept: list, n: int) -> list[Candidate]:
    """Candidates of one step, best first: (B=1) logits -> the top ``n`` by p(a) p(o | a)."""
    p_a = torch.softmax(action_logits, dim=-1).tolist()
    out = [Candidate(a, None, p_a[i]) for i, a in enumerate(POLICY_ACTIONS) if i not in INTERACTION_INDICES]
    if kept:
        p_o = torch.softmax(object_logits[:, : len(kept)], dim=-1).nan_to_num(0.0).tolist()
        for j, ai in enumerate(INTERACTION_INDICES):
            for k, det in enumerate(kept):
                out.append(Candidate(POLICY_ACTIONS[ai], np.asarray(det.mask, bool), p_a[ai] * p_o[j][k], note=k))
    out.sort(key=lambda c: -c.score)
    return out[:n]


def same_candidate(a: Candidate, b: Candidate) -> bool:
    """The same action on the same pixels (navigation: the same action)."""
    if a.action != b.action:
        return False
    if a.mask is None or b.mask is None:
        return a.mask is None and b.mask is None
    return a.mask.shape == b.mask.shape and bool(np.array_equal(a.mask, b.mask))


def without_repeat(candidates: list[Candidate], failed: Candidate | None) -> list[Candidate]:
    """Drop the candidate that just failed: the world is deterministic, so the same action from the
    same pose on the same pixels fails again (an imitation policy never saw its expert fail)."""
    if failed is None:
        return candidates
    return [c for c in candidates if not same_candidate(c, failed)]


class LearnedAgent:
    """LSTM-L or VLN-BERT-L driven step by step from observations."""

    def __init__(self, model, spec: InputSpec, n_candidates: int = 8, encoder: SentenceEncoder | None = None,
                 name: str | None = None):
        self.model = model.eval()
        self.spec = spec
        self.name = name or model.kind
        self.panorama = bool(getattr(model, "panorama", False))
        self.n_candidates = n_candidates
        self._encoder = encoder  # built on the first instruction: checking a checkpoint needs none
        self.class_index = {c: i for i, c in enumerate(object_classes())}
        self._state = None
        self._memory: np.ndarray | None = None
        self._lang_key: tuple | None = None
        self._lang: tuple[torch.Tensor, torch.Tensor] | None = None
        self._prepared: dict = {}  # the model's per-instruction work for the fed instruction
        self._last: list[Candidate] = []

    @property
    def encoder(self) -> SentenceEncoder:
        if self._encoder is None:
            self._encoder = SentenceEncoder(self.spec.encoder, self.spec.max_sentence_tokens)
        return self._encoder

    @classmethod
    def load(cls, folder: str | Path, kind: str | None = None, n_candidates: int = 8) -> LearnedAgent:
        from stages.agents.learned.checkpoint import load_model, model_path

        model, d = load_model(model_path(folder), kind)
        return cls(model, InputSpec(**d["inputs"]), n_candidates)

    def reset(self, task: Task) -> None:
        self._state = None
        self._memory = None
        self._lang_key = None
        self._last = []

    def _language(self, instruction: Instruction) -> tuple[torch.Tensor, torch.Tensor]:
        key = (instruction.goal, *instruction.steps)
        if key != self._lang_key:
            parts = self.encoder.encode(list(key))
            tokens = instruction_tokens(parts, self.spec.max_instruction_tokens)
            self._lang = pad_instructions([tokens])
            self._prepared = self.model.prepare(*self._lang)
            self._lang_key = key
        assert self._lang is not None
        return self._lang

    @torch.inference_mode()
    def act(self, obs: Observation, instruction: Instruction) -> list[Candidate]:
        if obs.rgb is None:
            raise ValueError("a learned agent needs the frame: the runner must hand it obs.rgb")
        dets = list(obs.detections or [])
        side = list(obs.panorama) if self.panorama else None
        if self.panorama and side is None:
            raise ValueError("VLN-BERT-L needs the panorama: the runner must hand it obs.panorama")
        prev = NO_ACTION if obs.last_action is None else ACTION_INDEX[obs.last_action]
        s = self.spec
        x, table = step_input(obs.rgb, dets, side, prev, obs.last_success, self.class_index, s.max_objects,
                              s.side_objects, s.frame_size)
        lang, mask = self._language(instruction)
        if self._state is None:
            self._state = self.model.init_state(lang, mask)
        out = self.model.step(self._state, lang, mask, view_tensors([x], self.panorama), **self._prepared)
        self._state = out.state
        self._memory = out.memory[0].numpy().copy()
        failed = None
        if not obs.last_success and obs.last_rank is not None and obs.last_rank < len(self._last):
            failed = self._last[obs.last_rank]
        ranked = rank_candidates(out.action_logits[0], out.object_logits[0], table.kept, self.n_candidates + 1)
        self._last = without_repeat(ranked, failed)[: self.n_candidates]
        return self._last

    def state(self) -> np.ndarray | None:
        return self._memory
