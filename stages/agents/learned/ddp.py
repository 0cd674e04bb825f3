"""Imitation data-parallel: torch DDP on CPU with the gloo backend (``train_agent.bc.processes``).

This process is rank 0: it keeps the training loop, the model selection and every file. Ranks 1..W-1
are spawned processes that only take their share of each batch. Every rank holds the whole model;
DDP broadcasts rank 0's weights at the start and averages the gradients of each step. A batch is
split across the ranks (rank r takes items r, r+W, ...), and each rank's loss is its share's
summed cross-entropy over the whole batch's counts, times W: averaged, the gradient is the
one-process batch's mean loss's, so the steps equal one process's up to float order (and the
dropout masks, which each rank draws itself). AdamW can let float order grow: a gradient near
zero moves its weight by a whole step either way.
"""

from __future__ import annotations

import contextlib
import datetime
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn

from stages.agents.learned.engine import imitation_sums

# The ranks meet and step within START (a rank that fails to start is an error by then); between
# epochs the helpers wait up to WAIT for the next while rank 0 selects a model (evaluation episodes).
START = datetime.timedelta(minutes=10)
WAIT = datetime.timedelta(days=1)
STOP = -1


class _Unroll(nn.Module):
    """The policy's teacher-forced unroll as a forward pass, which is what DDP wraps. The values are
    left out: the imitation loss reads no critic, and an output DDP sees is one it waits gradients for."""

    def __init__(self, model: nn.Module):
        super().__init__()
        self.model = model

    def forward(self, batch: dict[str, torch.Tensor]):
        act, obj, _ = self.model.unroll(batch)
        return act, obj, None


@dataclass(frozen=True)
class Setup:
    """What a helper rank needs to build its copy: the data, the model's kind and config, the recipe."""

    kind: str
    config: dict[str, Any]
    p: Any  # TrainAgentParams
    train: Path
    tracking: bool
    milestones: str | None


class Ranks:
    """Rank 0's side of the DDP group: start the helpers, step the batches, stop them."""

    def __init__(self, setup: Setup, model: nn.Module, opt: torch.optim.Optimizer, ds):
        self.setup, self.model, self.opt, self.ds = setup, model, opt, ds
        self.world = setup.p.bc.processes
        self.ddp: nn.Module | None = None
        self.control: Any = None
        self._stack = contextlib.ExitStack()
        self._procs: Any = None

    def __enter__(self) -> Ranks:
        import torch.multiprocessing as mp

        from stages.threads import set_threads

        folder = self._stack.enter_context(tempfile.TemporaryDirectory(prefix="mtrack_ddp_"))
        init = f"file://{folder}/rendezvous"
        self._procs = mp.start_processes(_helper, args=(init, self.world, os.getpid(), self.setup),
                                         nprocs=self.world - 1, join=False, start_method="spawn")
        set_threads(share_threads(self.setup.p.threads, self.world))
        dist.init_process_group("gloo", init_method=init, rank=0, world_size=self.world, timeout=START)
        self.control = dist.new_group(timeout=WAIT)
        self.ddp = _wrap(self.model)
        dist.broadcast_object_list([self.opt.state_dict()], src=0)
        return self

    def epoch(self, epoch: int) -> None:
        """Tell the helpers which epoch's batches to take (they derive them as rank 0 does)."""
        from stages.threads import set_threads

        set_threads(share_threads(self.setup.p.threads, self.world))  # the model selection reset them
        dist.broadcast(torch.tensor([epoch]), src=0, group=self.control)

    def step(self, idx: list[int]) -> tuple[float, float]:
        """One optimizer step on a batch; the whole batch's loss and action accuracy."""
        assert self.ddp is not None
        return shard_step(self.ddp, self.model, self.opt, self.ds, idx, 0, self.world, self.setup)

    def __exit__(self, kind, exc, tb) -> None:
        from stages.threads import set_threads

        try:
            if exc is None:
                dist.broadcast(torch.tensor([STOP]), src=0, group=self.control)
                while not self._procs.join():
                    pass
            else:  # the helpers may be inside a collective that will never complete
                for proc in self._procs.processes:
                    proc.terminate()
        finally:
            if dist.is_initialized():
                dist.destroy_process_group()
            set_threads(self.setup.p.threads)
            self._stack.close()


def share_threads(threads: int, world: int) -> int:
    """Each rank's torch threads: the recipe's, shared out among the ranks."""
    return max(1, threads // world)


def _wrap(model: nn.Module) -> nn.Module:
    from torch.nn.parallel import DistributedDataParallel

    # The imitation loss reads no critic: its parameters get no gradient in this phase.
    # Buffers (the class names' features) are synced once, at the start: no rank changes them.
    return DistributedDataParallel(_Unroll(model), find_unused_parameters=True, forward_sync_buffers=False)


def shard_step(ddp: nn.Module, model: nn.Module, opt: torch.optim.Optimizer, ds, idx: list[int], rank: int,
               world: int, setup: Setup) -> tuple[float, float]:
    """Rank ``rank``'s part of one step on the batch ``idx``. A rank left without items (a short
    last batch) runs one item at weight 0, so that every rank joins the gradient's reduction."""
    bc = setup.p.bc
    mine = idx[rank::world]
    weight = 1.0 if mine else 0.0
    batch = ds.batch(mine or idx[:1], setup.tracking, _segments(setup), bc.max_episode_steps)
    s = imitation_sums(ddp, batch)
    counts = torch.tensor([s.steps, s.targets, s.correct], dtype=torch.float64) * weight
    dist.all_reduce(counts)
    steps, targets, correct = counts.tolist()
    loss = s.action / max(steps, 1.0)
    if targets:
        loss = loss + bc.object_weight * s.object / targets
    loss = weight * loss
    opt.zero_grad()
    (world * loss).backward()  # DDP averages the ranks' gradients: the sum of the shares' terms
    torch.nn.utils.clip_grad_norm_(model.parameters(), bc.grad_clip)
    opt.step()
    total = loss.detach().to(torch.float64).reshape(1)
    dist.all_reduce(total)
    return float(total), correct / max(steps, 1.0)


_SEGMENTS: dict[str | None, Any] = {}


def _segments(setup: Setup):
    """The train annotations' segments (tracking on), built once per process."""
    if not setup.tracking:
        return None
    if setup.milestones not in _SEGMENTS:
        from stages.agents.learned.train import _segments as build

        _SEGMENTS[setup.milestones] = build(setup.milestones)
    return _SEGMENTS[setup.milestones]


def _helper(i: int, init: str, world: int, parent: int, setup: Setup) -> None:
    """A helper rank (1 + i): its own copy of the data and the model, stepping its shares until told to stop."""
    from stages.agents.learned.checkpoint import build_model
    from stages.agents.learned.dataset import ImitationSet
    from stages.agents.learned.train import _batches
    from stages.threads import set_threads
    from stages.workers import exit_with_parent

    exit_with_parent(parent)
    rank, p = 1 + i, setup.p
    set_threads(share_threads(p.threads, world))
    im = p.imitation
    ds = ImitationSet(setup.train, im.max_objects, im.side_objects, im.frame_size, im.max_instruction_tokens)
    model = build_model(setup.kind, setup.config).train()  # its weights: rank 0's, broadcast by DDP
    opt = torch.optim.AdamW(model.parameters())
    dist.init_process_group("gloo", init_method=init, rank=rank, world_size=world, timeout=START)
    control = dist.new_group(timeout=WAIT)
    ddp = _wrap(model)
    state = [None]
    dist.broadcast_object_list(state, src=0)
    opt.load_state_dict(state[0])  # the learning rate and weight decay with it
    try:
        while True:
            msg = torch.tensor([0])
            dist.broadcast(msg, src=0, group=control)
            epoch = int(msg)
            if epoch == STOP:
                break
            torch.manual_seed(int(np.random.SeedSequence([p.seed, epoch, rank]).generate_state(1)[0]))
            for idx in _batches(ds, p.bc.batch_size, p.seed + epoch, p.bc.max_batches_per_epoch):
                shard_step(ddp, model, opt, ds, idx, rank, world, setup)
    finally:
        dist.destroy_process_group()
