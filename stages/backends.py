"""Where units of work run: in this process, in local worker processes, or on Ray actors.

A backend starts ``workers`` workers; each builds its state once (``build(*args)``: for an
evaluation, the milestones, perception and agent) and then runs the units it is handed
(``state(unit)``). Results come back to the caller, which alone writes them: its files stay the
only state, whichever backend ran the work. A call may hand every unit one ``shared`` value as
well (``state(unit, shared)``: a policy's weights for a round of rollouts), which each worker
reads once per call rather than once per unit (local processes from a file, Ray actors from the
object store). Ray is an optional extra (``pip install -e '.[ray]'``);
a Ray worker whose process or node dies is restarted and its unit run again, so nothing is lost.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import multiprocessing as mp
import os
import pickle
import socket
import tempfile
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from stages.errors import MtrackError
from stages.progress import note
from stages.workers import deferred, pool_initializer

BACKENDS = ("local", "ray")
RAY_EXTRA = "pip install -e '.[ray]'"
# How often one Ray worker may die (and be restarted, its unit rerun) before the run gives up.
RAY_RESTARTS = 3
# Settings a worker on another machine needs from the command's environment (a local instance's
# workers inherit all of it).
FORWARDED_ENV = ("NLTK_DATA", "HF_HUB_OFFLINE", "TRANSFORMERS_OFFLINE", "OMP_WAIT_POLICY", "MTRACK_PROGRESS")

Results = Callable[..., Iterator[tuple[Any, Any]]]  # (units, shared=None) -> (unit, result) as they finish


class Backend(Protocol):
    name: str

    def open(self, build: Callable[..., Callable[..., Any]], args: tuple, workers: int,
             reuse: bool = False) -> contextlib.AbstractContextManager[Results]:
        """Start the workers; the context's value maps units (and an optional shared value) to
        ``(unit, result)`` as they finish. Called once unless ``reuse``: then as often as the caller
        likes, the workers kept until the context ends."""
        ...


def make_backend(name: str, address: str | None = None, flag: str = "--backend") -> Backend:
    """The backend ``name`` names; a user error for an unknown one or a missing Ray, naming ``flag``
    (the option or params key the name came from)."""
    if name not in BACKENDS:
        raise MtrackError(f"{flag}: unknown backend '{name}' (known: {', '.join(BACKENDS)})")
    if name == "local":
        if address is not None:
            raise MtrackError("--address: joins a Ray cluster, so it needs --backend ray")
        return LocalBackend()
    return RayBackend(address, flag=flag)


# --- local processes ---------------------------------------------------------------------------

_STATE: Callable[[Any], Any] | None = None
_SHARED: tuple[str | None, Any] = (None, None)  # (file, value): the shared value this process last read


def _build_state(build: Callable[..., Callable[[Any], Any]], *args: Any) -> None:
    global _STATE  # one state per process: built once, reused for every unit it is handed
    _STATE = build(*args)


def _call(state: Callable[..., Any], unit: Any, shared: Any) -> Any:
    return state(unit) if shared is None else state(unit, shared)


def _run_unit(job: tuple[Any, str | None]) -> Any:
    """``job``: a unit and the file holding the call's shared value (None: no shared value)."""
    global _SHARED
    assert _STATE is not None
    unit, path = job
    if path is None:
        return _call(_STATE, unit, None)
    if _SHARED[0] != path:
        with open(path, "rb") as f:
            _SHARED = (path, pickle.load(f))
    return _call(_STATE, unit, _SHARED[1])


class LocalBackend:
    """One worker: this process. More: spawned processes that exit with this one (stages.workers).

    A call's shared value is pickled once into a file of a private temporary folder, and each
    worker reads it once, rather than once per unit through the pool's pipe (a policy's weights
    are megabytes).
    """

    name = "local"

    @contextlib.contextmanager
    def open(self, build, args, workers, reuse=False) -> Iterator[Results]:
        if workers == 1:
            state = build(*args)
            yield lambda units, shared=None: ((u, _call(state, u, shared)) for u in units)
            return
        with tempfile.TemporaryDirectory(prefix="mtrack-shared-") as tmp, \
                mp.get_context("spawn").Pool(workers, initializer=pool_initializer,
                                             initargs=deferred(_build_state, build, *args)) as pool:
            calls = itertools.count()

            def results(units, shared=None):
                path = None
                if shared is not None:
                    n = next(calls)
                    path = os.path.join(tmp, f"shared-{n}.pkl")
                    with open(path, "wb") as f:
                        pickle.dump(shared, f, protocol=pickle.HIGHEST_PROTOCOL)
                    # Two calls back: its units were all handed back before the last call began.
                    with contextlib.suppress(FileNotFoundError):
                        os.remove(os.path.join(tmp, f"shared-{n - 2}.pkl"))
                return zip(units, pool.imap(_run_unit, [(u, path) for u in units]), strict=True)

            yield results


# --- Ray ------------------------------------------------------------------------------------------

class RayWorker:
    """A Ray actor's body: the state built once, then one unit per call.

    It works in the command's folder where that exists (relative input paths then mean the same on
    a node that mounts the same tree). A state that cannot be built (an input path this node does
    not see) is reported with the node's name on the first call, not retried like a crash.
    """

    def __init__(self, build: Callable[..., Callable[[Any], Any]], args: tuple, cwd: str):
        if os.path.isdir(cwd):
            os.chdir(cwd)
        self.state: Callable[[Any], Any] | None = None
        self.failed = ""
        self.shared_ref: Any = None  # the object-store ref of the shared value last fetched, and that value
        self.shared: Any = None
        try:
            self.state = build(*args)
        except Exception as exc:
            self.failed = f"a worker on {socket.gethostname()} could not start: {type(exc).__name__}: {exc}"

    def run(self, unit: Any, shared: list | None = None) -> Any:
        """``shared``: None, or a one-item list holding the shared value's ref. Nested, Ray leaves it
        unresolved, so the value is fetched and unpickled once per call of the backend, not per unit."""
        if self.state is None:
            return StartFailed(self.failed)
        if shared is None:
            return _call(self.state, unit, None)
        if shared[0] != self.shared_ref:
            import ray

            self.shared, self.shared_ref = ray.get(shared[0]), shared[0]
        return _call(self.state, unit, self.shared)


@dataclass(frozen=True)
class StartFailed:
    message: str


def import_ray(flag: str = "--backend"):
    try:
        import ray
    except ImportError as exc:
        raise MtrackError(f"{flag} ray: Ray is not installed ({exc.name or 'ray'} missing); "
                          f"install the extra: {RAY_EXTRA}") from None
    return ray


class RayBackend:
    """Ray actors, one CPU each: on a local instance of ``workers`` CPUs started and stopped here,
    or on the cluster at ``address`` (``auto``: the one `ray start` runs on this machine)."""

    name = "ray"

    def __init__(self, address: str | None = None, restarts: int = RAY_RESTARTS, flag: str = "--backend"):
        self.ray = import_ray(flag)
        self.address = address
        self.restarts = restarts

    def _connect(self, workers: int) -> bool:
        """Join or start Ray; True when this call started the connection (and so ends it)."""
        ray = self.ray
        if ray.is_initialized():  # a caller that set Ray up itself (a notebook, a bench) keeps it
            return False
        quiet = dict(include_dashboard=False, logging_level=logging.WARNING)
        if self.address is None:
            ray.init(address="local", num_cpus=workers, **quiet)
            return True
        env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
        try:
            ray.init(address=self.address, runtime_env={"env_vars": env}, **quiet)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise MtrackError(f"--address {self.address}: cannot join a Ray cluster there ({first})") from None
        return True

    def describe(self, started: bool) -> str:
        ray = self.ray
        nodes = [n for n in ray.nodes() if n.get("Alive")]
        where = ("a local Ray instance" if started and self.address is None else
                 f"the Ray cluster at {self.address}" if started else "the Ray instance this process had joined")
        return f"{len(nodes)} node(s), {self.cpus()} CPUs in {where}"

    def cpus(self) -> int:
        return int(self.ray.cluster_resources().get("CPU", 0))

    @contextlib.contextmanager
    def open(self, build, args, workers, reuse=False) -> Iterator[Results]:
        """Unless ``reuse``, call the context's value once: as the units run out, the workers with
        nothing left to do are ended, so that the CPUs they held can go to a worker Ray restarts for
        a unit still to rerun."""
        ray = self.ray
        started = self._connect(workers)
        try:
            cpus = self.cpus()
            if 0 < cpus < workers:  # actors beyond the cluster's CPUs would wait for ever, their units with them
                note(f"ray: --workers {workers}, but the cluster has {cpus} CPUs: {cpus} workers")
                workers = cpus
            actor = ray.remote(num_cpus=1, max_restarts=self.restarts, max_task_retries=self.restarts)(RayWorker)
            # The build arguments by value, not as one object-store ref: a restarted actor rebuilds
            # from them, and Ray cannot promise a shared ref outlives the worker that owned it.
            actors = [actor.remote(build, args, os.getcwd()) for _ in range(workers)]
            note(f"ray: {workers} workers on {self.describe(started)}")
            try:
                yield lambda units, shared=None: self._results(actors, units, shared, reuse)
            finally:
                for a in actors:
                    ray.kill(a)
        finally:
            if started:
                ray.shutdown()

    def _results(self, actors: list, units: Sequence[Any], shared: Any = None,
                 reuse: bool = False) -> Iterator[tuple[Any, Any]]:
        """Each actor holds one unit at a time and gets the next as it hands one back (so fast and
        slow workers even out); results are taken in the order they finish (``ray.wait``). The shared
        value goes into the object store once, and each actor fetches it once (RayWorker.run)."""
        ray = self.ray
        todo = deque(units)
        running: dict[Any, tuple[Any, Any]] = {}  # result ref -> (unit, actor)
        extra = () if shared is None else ([ray.put(shared)],)

        def hand(a) -> None:
            if todo:
                u = todo.popleft()
                running[a.run.remote(u, *extra)] = (u, a)
            elif not reuse:
                ray.kill(a)  # its share is done: free its CPU

        for a in actors:
            hand(a)
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            ref = ready[0]
            u, a = running.pop(ref)
            try:
                result = ray.get(ref)  # ready: this does not wait
            except ray.exceptions.RayActorError as exc:
                cause = " ".join(str(exc).split())[:300]
                raise MtrackError(f"ray: a worker died {self.restarts + 1} times, so the run stops; the finished "
                                  f"parts are kept and the next run resumes ({cause})") from None
            if isinstance(result, StartFailed):
                raise MtrackError(f"ray: {' '.join(result.message.split())}")
            hand(a)
            yield u, result
