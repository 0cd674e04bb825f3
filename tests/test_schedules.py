"""The one learning-rate schedule the detector and the milestone builder train with."""

from __future__ import annotations

import math

import pytest
import torch

from stages.schedules import Schedule, lr_factor


def test_linear_schedule_falls_to_zero_over_the_budget():
    assert lr_factor("constant", 50, 100) == 1.0
    assert lr_factor("linear", 0, 100) == 1.0
    assert lr_factor("linear", 50, 100) == 0.5
    assert lr_factor("linear", 99, 100) == pytest.approx(0.01)
    assert lr_factor("linear", 120, 100) == 0.0  # resumed past the budget: no negative rates


def test_warmup_then_cosine_to_the_floor():
    assert lr_factor("cosine", 0, 110, warmup=10, floor=0.02) == pytest.approx(0.1)
    assert lr_factor("cosine", 9, 110, warmup=10, floor=0.02) == pytest.approx(1.0)
    assert lr_factor("cosine", 10, 110, warmup=10, floor=0.02) == pytest.approx(1.0)
    assert lr_factor("cosine", 60, 110, warmup=10, floor=0.02) == pytest.approx(0.02 + 0.98 * 0.5)
    assert lr_factor("cosine", 110, 110, warmup=10, floor=0.02) == pytest.approx(0.02)
    assert lr_factor("cosine", 500, 110, warmup=10, floor=0.02) == pytest.approx(0.02)


def test_a_spent_time_budget_anneals_ahead_of_the_steps():
    # A run that spent 3/4 of its wall-clock budget at a quarter of its steps is 3/4 through.
    f = lr_factor("cosine", 25, 100, progress=0.75)
    assert f == pytest.approx(0.5 * (1 + math.cos(math.pi * 0.75)))
    assert lr_factor("cosine", 25, 100, progress=0.1) == pytest.approx(lr_factor("cosine", 25, 100))


def test_unknown_schedule_is_refused():
    with pytest.raises(ValueError, match="step"):
        lr_factor("step", 0, 10)


def test_schedule_scales_each_group_from_its_base_not_from_a_resumed_rate():
    a, b = torch.nn.Parameter(torch.zeros(1)), torch.nn.Parameter(torch.zeros(1))
    opt = torch.optim.SGD([{"params": [a], "lr": 0.5}, {"params": [b], "lr": 0.5}], lr=0.5)
    # As after loading a checkpoint: the groups hold rates the schedule had already scaled.
    sched = Schedule(opt, "linear", total=10, base=[1.0, 0.1])
    assert [g["lr"] for g in opt.param_groups] == pytest.approx([1.0, 0.1])
    assert sched.update(5) == pytest.approx(0.5)
    assert [g["lr"] for g in opt.param_groups] == pytest.approx([0.5, 0.05])
    assert sched.lr == pytest.approx(0.5)
    with pytest.raises(ValueError, match="2 parameter groups"):
        Schedule(opt, "linear", total=10, base=[1.0])
