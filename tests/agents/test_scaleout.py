"""Training the learned agents across processes: A2C rollouts on workers (local processes or Ray
actors) replayed by the learner, and imitation data-parallel with torch DDP. Where the work runs
must not change what is learned. On the tests' generated world; no ALFRED copy needed."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from stages.agents.learned import checkpoint as ckpt
from stages.agents.learned.rollout import Roller, RolloutWorker
from stages.agents.learned.train import episode_seed, input_spec, model_config
from stages.alfred.reader import locate
from stages.evaluate.runner import episode_list
from stages.track.params import TrackParams
from stages.world.params import WorldParams
from tests.agents.test_learned import _train, data, tiny_params, world  # noqa: F401  (fixtures)


def _weights(out) -> dict[str, torch.Tensor]:
    return ckpt.load(out / "checkpoint.pt")["model"]


def _a2c_run(world, data, out, **a2c) -> dict[str, torch.Tensor]:  # noqa: F811
    """One imitation epoch, then two A2C updates of three envs with the given rollout settings."""
    p = tiny_params()
    m = _train(world, data, out, bc=dataclasses.replace(p.bc, epochs=1),
               a2c=dataclasses.replace(p.a2c, envs=3, **a2c))
    assert m["updates"] == 2
    return _weights(out)


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> None:
    """The same rollouts, so the same updates up to float order: the learner's BLAS rounds by memory
    layout, which differs with what else ran in its process (about 1e-8 here). One episode sampled
    otherwise moves the weights by 1e-4 or more."""
    assert a.keys() == b.keys()
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6, msg=lambda m, k=k: f"{k}: {m}")


@pytest.fixture(scope="module")
def one_worker(world, data, tmp_path_factory) -> dict[str, torch.Tensor]:  # noqa: F811
    """The default: one rollout worker, this process."""
    return _a2c_run(world, data, tmp_path_factory.mktemp("one_worker"))


def test_the_replay_gives_the_log_probs_the_rollout_sampled_under_its_masking(world):  # noqa: F811
    p = tiny_params()
    config = model_config("lstm", p, 384)
    torch.manual_seed(0)
    model = ckpt.build_model("lstm", config).eval()
    worker = RolloutWorker(str(world), WorldParams(), TrackParams(), True, None, "lstm", config, input_spec(p),
                           p.rewards, 1)
    items = [(t, r, episode_seed(0, 0, i)) for i, (t, r) in enumerate(episode_list(locate(world), "train")[:3])]
    trajs = worker((0, items, 40), (0, model.state_dict()))
    # The rollout met what the masking is for: views without objects, a move that had just failed.
    assert any(k == 0 for t in trajs for k in t.kept) and any(b >= 0 for t in trajs for b in t.blocked)
    assert any(o >= 0 for t in trajs for o in t.objects)
    logp, ent, val, rew, valid, boot = Roller(model, input_spec(p), p.rewards, worker.roller.encoder).replay(trajs)
    assert logp.requires_grad and val.requires_grad
    sampled = torch.zeros_like(logp)
    for i, t in enumerate(trajs):
        sampled[i, : len(t.logp)] = torch.tensor(t.logp)
        assert int(valid[i].sum()) == len(t.actions)
        assert rew[i, : len(t.rewards)].tolist() == pytest.approx(t.rewards)
    # The same weights, the same inputs: only float order may differ (a batch of 3 both times).
    torch.testing.assert_close(logp[valid], sampled[valid], rtol=0, atol=1e-5)
    # And the same seeds sample the same episodes again.
    again = worker((0, items, 40), (0, model.state_dict()))
    assert [t.actions for t in again] == [t.actions for t in trajs]


@pytest.mark.slow
def test_two_local_rollout_workers_train_the_same_weights_as_one(world, data, tmp_path, one_worker):  # noqa: F811
    _same(_a2c_run(world, data, tmp_path / "two", workers=2), one_worker)


@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_ray_rollout_workers_train_the_same_weights_as_the_local_worker(world, data, tmp_path,  # noqa: F811
                                                                          one_worker):
    ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    _same(_a2c_run(world, data, tmp_path / "ray", backend="ray", workers=2), one_worker)
    assert not ray.is_initialized()  # the local instance it started is stopped


def _imitation_run(world, data, out, processes: int) -> list[dict]:  # noqa: F811
    """Two imitation epochs of LSTM-L without dropout (each rank draws its own masks: with dropout the
    curves agree in distribution only), no A2C."""
    import csv

    p = tiny_params()
    _train(world, data, out, bc=dataclasses.replace(p.bc, epochs=2, processes=processes),
           a2c=dataclasses.replace(p.a2c, updates=0), lstm=dataclasses.replace(p.lstm, dropout=0.0))
    with open(out / "curves.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["phase"] == "imitation"]
    return rows


@pytest.mark.slow
def test_imitation_on_two_ddp_processes_follows_the_one_process_loss_curve(world, data, tmp_path):  # noqa: F811
    one = _imitation_run(world, data, tmp_path / "one", 1)
    two = _imitation_run(world, data, tmp_path / "two", 2)
    assert len(one) == len(two) == 2
    # The same global batches, each split over the two ranks with the loss summed over the whole
    # batch's counts: the same gradients up to float order, which AdamW lets grow (a gradient near
    # zero moves its weight a whole step either way). Stated tolerance: the first epoch's training
    # loss within 2e-3, every epoch's training and valid_seen loss within 1% and accuracy within 0.02
    # (measured on 2 cores: both epochs' losses and accuracy the same to curves.csv's 4 decimals).
    assert float(two[0]["imitation_loss"]) == pytest.approx(float(one[0]["imitation_loss"]), abs=2e-3)
    for a, b in zip(one, two, strict=True):
        for k in ("imitation_loss", "valid_loss"):
            assert float(b[k]) == pytest.approx(float(a[k]), rel=0.01), (a["epoch"], k)
        assert float(b["action_accuracy"]) == pytest.approx(float(a["action_accuracy"]), abs=0.02), a["epoch"]
