"""`mtrack evaluate --backend ray`: the same bytes as the local backend, resume across backends, and a
Ray worker killed mid-run loses nothing (its unit is run again, no episode counted twice)."""

from __future__ import annotations

import collections
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
from typer.testing import CliRunner

from mtrack_cli.main import app
from stages.artifacts import read_table
from stages.evaluate.schemas import EPISODES
from tests.commands import one_error_line

REPO = Path(__file__).resolve().parents[2]
runner = CliRunner()
# Thirty episodes of the generated world's train split, one per unit: enough units that a worker is
# still busy once the first ones are written. Two workers, as on a 2-CPU test machine.
SPEC = ["--split", "train", "--agent", "perturbed", "--tracker", "gt", "--workers", "2", "--run", "r"]
N = 30


def ray_group(fn):
    """The Ray tests start Ray instances of 2 CPUs (each worker imports torch: seconds): one at a time
    (make test runs xdist with --dist loadgroup)."""
    return pytest.mark.slow(pytest.mark.xdist_group("ray")(fn))


def args(world: Path, out: Path, params: Path, *extra: str) -> list[str]:
    return ["evaluate", *SPEC, "--alfred", str(world), "--out", str(out), "--params", str(params), *extra]


@pytest.fixture(scope="module")
def params(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("params") / "params.yaml"
    p.write_text("evaluate:\n  chunk: 1\n")
    return p


@pytest.fixture(scope="module")
def undisturbed(generated_root, params, tmp_path_factory) -> Path:
    """The run on the local backend (two processes), nothing interrupting it."""
    out = tmp_path_factory.mktemp("local")
    res = runner.invoke(app, args(generated_root, out, params, "--limit", str(N), "--backend", "local"))
    assert res.exit_code == 0, res.output
    return out / "r"


def ray_processes() -> list[psutil.Process]:
    """Ray's own processes started under this one (a local instance's GCS server and raylet)."""
    out = []
    for p in psutil.Process().children(recursive=True):
        try:
            if p.name() in ("gcs_server", "raylet"):
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


@ray_group
def test_ray_writes_the_local_backends_bytes(generated_root, params, tmp_path, undisturbed):
    ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    out = tmp_path / "ev"
    res = runner.invoke(app, args(generated_root, out, params, "--limit", str(N), "--backend", "ray"))
    assert res.exit_code == 0, res.output
    for name in ("episodes.parquet", "steps.parquet", "metrics.json"):
        assert (out / "r" / name).read_bytes() == (undisturbed / name).read_bytes(), name
    # The local Ray instance it started is stopped.
    assert not ray.is_initialized()
    gone, alive = psutil.wait_procs(ray_processes(), timeout=10)
    assert not alive, f"the local Ray instance outlived the command: {alive}"


def start(argv: list[str], cwd: Path, err) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO), "MTRACK_PROGRESS": "0"}
    return subprocess.Popen([sys.executable, "-m", "mtrack_cli.main", *argv], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=err)


def kill_a_busy_worker(proc: subprocess.Popen, parts: Path, more_than: int = 0,
                      timeout: float = 240.0) -> tuple[int, int]:
    """SIGKILL one Ray worker process of ``proc`` while it runs a unit, once it has written a first
    part (more than ``more_than``); returns its pid and how many parts there were then."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the run ended (rc {proc.returncode}) before a worker could be killed mid-run")
        done = len(list(parts.glob("part_*.episodes.parquet")))
        if done > more_than:
            for p in psutil.Process(proc.pid).children(recursive=True):
                try:
                    busy = p.cmdline()[:1] == ["ray::RayWorker.run"]
                except psutil.Error:
                    continue
                if busy:
                    os.kill(p.pid, signal.SIGKILL)
                    return p.pid, done
        time.sleep(0.02)
    proc.kill()
    pytest.fail(f"no busy Ray worker within {timeout} s")


@ray_group
def test_a_ray_worker_killed_mid_run_loses_nothing_and_counts_nothing_twice(generated_root, params, tmp_path,
                                                                           undisturbed):
    pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    out = tmp_path / "ev"
    # The local backend (in this process) did the first ten episodes; Ray resumes from its parts.
    res = runner.invoke(app, args(generated_root, out, params, "--limit", "10", "--backend", "local",
                                  "--workers", "1"))
    assert res.exit_code == 0, res.output
    seeded = len(list((out / "r" / "parts").glob("part_*.episodes.parquet")))
    with open(tmp_path / "stderr.txt", "w+b") as err:
        proc = start(args(generated_root, out, params, "--limit", str(N), "--backend", "ray"), tmp_path, err)
        try:
            pid, done = kill_a_busy_worker(proc, out / "r" / "parts", more_than=seeded)
            proc.wait(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
        err.seek(0)
        text = err.read().decode()
        assert proc.returncode == 0, text[-2000:]
    assert "resumed: 10 episodes" in text
    assert seeded < done < N and not psutil.pid_exists(pid)
    # Every episode in exactly one part (the killed worker's unit written once, by its rerun) ...
    seen = collections.Counter()
    for f in (out / "r" / "parts").glob("part_*.episodes.parquet"):
        e = read_table(f, EPISODES, columns=["task", "repeat_idx"])
        seen.update(zip(e["task"], e["repeat_idx"], strict=True))
    assert len(seen) == N and set(seen.values()) == {1}
    # ... and the tables those of the undisturbed run, to the byte.
    for name in ("episodes.parquet", "steps.parquet", "metrics.json"):
        assert (out / "r" / name).read_bytes() == (undisturbed / name).read_bytes(), name


def test_backend_ray_without_ray_says_how_to_install_it(generated_root, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` meets where the extra is not installed
    line = one_error_line(runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(generated_root),
                                              "--out", str(tmp_path / "out"), "--backend", "ray"]))
    assert line.startswith("error: --backend ray:") and "pip install -e '.[ray]'" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(("extra", "flag"), [(["--backend", "spark"], "--backend"),
                                             (["--address", "auto"], "--address")])
def test_a_backend_it_does_not_know_or_an_address_without_ray_is_refused(generated_root, tmp_path, extra, flag):
    line = one_error_line(runner.invoke(app, ["evaluate", "--split", "valid_unseen", "--alfred", str(generated_root),
                                              "--out", str(tmp_path / "out"), *extra]))
    assert line.startswith(f"error: {flag}:")
    assert not (tmp_path / "out").exists()


def test_a_ray_worker_that_cannot_see_an_input_reports_it_with_its_node(tmp_path):
    """The actor's body, in this process: what it hands the command instead of dying (a death would
    be retried, and Ray's tracebacks printed, four times over)."""
    from stages.agents.params import AgentParams
    from stages.backends import RayWorker, StartFailed
    from stages.evaluate.params import EvaluateParams
    from stages.evaluate.runner import RunSpec, Units
    from stages.track.params import TrackParams

    # The ALFRED root as a node that does not mount it sees it (the command's own checks passed).
    spec = RunSpec(run="r", split="valid_unseen", agent="expert", tracker="none", perception="oracle",
                   alfred=str(tmp_path / "not_mounted_here"), milestones=None, evaluate=EvaluateParams(),
                   track=TrackParams(), agents=AgentParams())
    got = RayWorker(Units, (spec,), os.getcwd()).run([(0, "some/task", 0)])
    assert isinstance(got, StartFailed)
    assert got.message.startswith(f"a worker on {socket.gethostname()} could not start: MtrackError: ")
    assert "not_mounted_here" in got.message


@ray_group
def test_a_node_that_goes_away_mid_run_loses_nothing(generated_root, params, tmp_path, undisturbed):
    """A cluster of two one-CPU nodes that the command joins (--address); the second is removed once a
    first part is written. Its worker is restarted on the head node, which has a free CPU only once
    the other worker's share is done and it is ended."""
    ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install -e '.[ray]'")
    from ray.cluster_utils import Cluster

    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        second = cluster.add_node(num_cpus=1)
        ray.init(address=cluster.address, logging_level="warning")
        cluster.wait_for_nodes()
        out = tmp_path / "ev"
        parts = out / "r" / "parts"
        with open(tmp_path / "stderr.txt", "w+b") as err:
            proc = start(args(generated_root, out, params, "--limit", str(N), "--backend", "ray",
                              "--address", cluster.address), tmp_path, err)
            try:
                deadline = time.monotonic() + 240
                while proc.poll() is None and time.monotonic() < deadline and not list(parts.glob("*.episodes.parquet")):
                    time.sleep(0.02)
                done = len(list(parts.glob("*.episodes.parquet")))
                cluster.remove_node(second)
                proc.wait(timeout=600)  # a run that waits for ever for a CPU fails here (slow on a loaded 2-core box)
            finally:
                if proc.poll() is None:
                    proc.kill()
            err.seek(0)
            assert proc.returncode == 0, err.read().decode()[-2000:]
    finally:
        ray.shutdown()
        cluster.shutdown()
    assert 0 < done < N
    for name in ("episodes.parquet", "steps.parquet", "metrics.json"):
        assert (out / "r" / name).read_bytes() == (undisturbed / name).read_bytes(), name


def test_a_backend_error_names_the_option_or_params_key_it_came_from(monkeypatch):
    from stages.backends import make_backend
    from stages.errors import MtrackError

    key = "params train_agent.a2c.backend"
    with pytest.raises(MtrackError, match=r"^params train_agent\.a2c\.backend: unknown backend 'nope'"):
        make_backend("nope", flag=key)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if the [ray] extra were not installed
    with pytest.raises(MtrackError, match=r"^params train_agent\.a2c\.backend ray: Ray is not installed"):
        make_backend("ray", flag=key)
    with pytest.raises(MtrackError, match=r"^--backend ray: Ray is not installed"):
        make_backend("ray")
