"""Agent checkpoints: plain data and tensors only, loaded with ``weights_only=True``.

``model.pt`` in an agent folder is the selected model (what evaluation loads); ``checkpoint.pt``
is the latest training state (model, optimizer, RNG states, phase and step, resolved params), from
which an interrupted ``train-agent`` resumes.
"""

from __future__ import annotations

import hashlib
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stages.agents.learned.features import POLICY_ACTIONS, object_classes
from stages.artifacts import atomic_path, read_torch
from stages.errors import MtrackError

FORMAT = "mtrack.agent/v1"


def build_model(kind: str, config: dict[str, Any]):
    """A policy module of ``kind`` from its config dict."""
    from stages.agents.learned.lstm import LSTMConfig, LSTMPolicy
    from stages.agents.learned.vlnbert import VLNBertConfig, VLNBertPolicy

    if kind == "lstm":
        return LSTMPolicy(LSTMConfig(**config))
    if kind == "vlnbert":
        return VLNBertPolicy(VLNBertConfig(**config))
    raise MtrackError(f"--agent: unknown learned agent '{kind}' (known: lstm, vlnbert)")


def save(path: Path, payload: dict[str, Any]) -> None:
    with atomic_path(path, ".pt") as tmp:
        torch.save({"format": FORMAT, **payload}, tmp)


def load(path: Path) -> dict[str, Any]:
    """Read a checkpoint; anything unreadable or of another format is one error naming the file."""
    d = read_torch(path, "agent checkpoint")
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        got = d.get("format") if isinstance(d, dict) else type(d).__name__
        raise MtrackError(f"{path}: field 'format' is {got!r}, expected {FORMAT!r}")
    return d


def check_compatible(path: Path, d: dict[str, Any], kind: str | None = None) -> None:
    """The checkpoint must be of the asked kind, with this build's classes and action set."""
    if kind is not None and d.get("kind") != kind:
        raise MtrackError(f"{path}: field 'kind' is {d.get('kind')!r}, but --agent is '{kind}'")
    if list(d.get("actions", [])) != list(POLICY_ACTIONS):
        raise MtrackError(f"{path}: field 'actions' differs from this build's action set")
    if list(d.get("classes", [])) != list(object_classes()):
        raise MtrackError(f"{path}: field 'classes' differs from this build's object classes")


def load_model(path: Path, kind: str | None = None):
    """The policy module stored in ``path`` (eval mode), its checkpoint dict."""
    d = load(path)
    check_compatible(path, d, kind)
    model = build_model(d["kind"], d["config"])
    try:
        model.load_state_dict(d["model"])
    except (RuntimeError, KeyError) as exc:
        raise MtrackError(f"{path}: field 'model' does not fit a {d['kind']} policy ({str(exc)[:160]})") from exc
    return model.eval(), d


def model_path(folder: str | Path) -> Path:
    """An agent folder's model.pt (a file path is taken as it is); missing is an error naming it."""
    path = Path(folder)
    path = path / "model.pt" if path.is_dir() else path
    if not path.is_file():
        raise MtrackError(f"{path}: no such agent model (train one with mtrack train-agent)")
    return path


def digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


def rng_state() -> dict[str, Any]:
    """Every RNG the training loop draws from, as plain data."""
    v, state, gauss = random.getstate()
    np_state = np.random.get_state()
    return {"torch": torch.get_rng_state(), "python": [v, list(state), gauss],
            "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]]}


def set_rng_state(s: dict[str, Any]) -> None:
    torch.set_rng_state(s["torch"])
    v, state, gauss = s["python"]
    random.setstate((v, tuple(state), gauss))
    name, keys, pos, has_gauss, cached = s["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
