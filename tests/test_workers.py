"""Commands that start worker processes: the workers exit when the command is killed, and an
interrupted `prepare --generate` leaves the world it was replacing as it was."""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

from stages.world.procgen import GenerateParams, generate

REPO = Path(__file__).resolve().parents[1]
SMALL = dict(n_train=4, n_valid=4, train_floor_plans=1, unseen_floor_plans=1, objects_per_task=6)


def digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def start(args: list[str], cwd: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MTRACK_PROGRESS": "0", "HF_HUB_OFFLINE": "1"}
    return subprocess.Popen([sys.executable, "-m", "mtrack_cli.main", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def kill_once_workers_run(proc: subprocess.Popen, n: int, timeout: float = 90.0,
                          ready=lambda: True) -> list[psutil.Process]:
    """SIGKILL ``proc`` once it has ``n`` worker processes and ``ready()``; returns its descendants."""
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kids = parent.children(recursive=True)
        if len(kids) >= n and ready():
            time.sleep(0.3)  # let them block in the pool, where they would otherwise wait for ever
            kids = parent.children(recursive=True)
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            return kids
        if proc.poll() is not None:
            pytest.fail(f"the command ended (rc {proc.returncode}) before it started {n} workers: "
                        f"{proc.stderr.read().decode()[-500:]}")
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    pytest.fail(f"no {n} workers within {timeout} s")


def assert_gone(procs: list[psutil.Process], within: float = 5.0) -> None:
    gone, alive = psutil.wait_procs(procs, timeout=within)
    for p in alive:  # clean up before failing
        p.kill()
    assert not alive, f"{len(alive)} of {len(procs)} workers outlived their killed parent by {within} s"


def test_killed_generate_leaves_the_old_world_and_no_workers(tmp_path):
    out = tmp_path / "generated"
    generate(GenerateParams(seed=3, validate="world", workers=1, **SMALL), out)
    (out / "tasks.parquet").write_bytes(b"the old world's table")  # stands for prepare's tables
    before = digest(out)
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"generate": {**SMALL, "n_train": 40, "n_valid": 6, "seed": 4,
                                                   "workers": 2, "validate": "world"}}))
    proc = start(["prepare", "--generate", "--out", str(out), "--params", str(params)], tmp_path)
    workers = kill_once_workers_run(proc, 1)
    assert_gone(workers)
    after = {k: v for k, v in digest(out).items() if not k.startswith(".generate-")}
    assert after == before  # the old world whole, its tables included

    # The next run clears the killed run's staging folder and swaps a new world in whole.
    info = generate(GenerateParams(seed=4, validate="geometry", workers=1, **SMALL), out)
    assert info.out_dir == out and not list(out.glob(".generate-*"))
    assert not (out / "tasks.parquet").exists()  # made from the old world: gone with it
    assert digest(out) != before and (out / "procgen.json").exists()


def test_an_interrupted_generate_leaves_the_old_world(tmp_path, monkeypatch):
    import importlib

    gmod = importlib.import_module("stages.world.procgen.generate")  # the package's 'generate' is the function

    out = tmp_path / "generated"
    generate(GenerateParams(seed=3, validate="geometry", workers=1, **SMALL), out)
    before = digest(out)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(gmod, "write_layouts", interrupted)
    with pytest.raises(KeyboardInterrupt):
        generate(GenerateParams(seed=4, validate="geometry", workers=1, **SMALL), out)
    assert digest(out) == before and not list(out.glob(".generate-*"))


def test_killed_evaluate_leaves_no_workers(tmp_path):
    world = tmp_path / "world"
    generate(GenerateParams(seed=3, validate="geometry", workers=1, **SMALL), world)
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump({"evaluate": {"chunk": 1}}))
    proc = start(["evaluate", "--split", "valid_unseen", "--alfred", str(world), "--out", str(tmp_path / "ev"),
                  "--workers", "2", "--params", str(params)], tmp_path)
    # Killed while the spawned workers still import the runner (seconds): they exit all the same.
    workers = kill_once_workers_run(proc, 2)
    assert_gone(workers)


def test_a_worker_exits_when_its_parent_is_killed(tmp_path):
    """The pool helper itself, with a parent that does nothing but wait."""
    script = tmp_path / "parent.py"
    script.write_text(
        "import time\n"
        "from stages.workers import process_pool\n"
        "with process_pool(2) as ex:\n"
        "    futs = [ex.submit(time.sleep, 600) for _ in range(2)]\n"
        "    time.sleep(600)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, str(script)], env=env, stderr=subprocess.PIPE)
    workers = kill_once_workers_run(proc, 2, timeout=30)
    assert_gone(workers)
