"""The Ray backend of :func:`grasp_mars.rollout.runner.run_rounds` (``--backend=ray``),
:func:`map_rounds`.

One actor per worker (one CPU each), kept for the whole Ray session and reused by every run in
it (the stages of grasp-mars-reproduce share them): an actor sets itself up for a run the first
time it gets one of its rounds, so a restarted actor sets itself up again before its retried
round. Actors restart without limit (``max_restarts=-1``) and a round whose worker died is run
again, up to ``--ray.round_retries`` times (3 by default, so a round that crashes its
simulator every time stops the run instead of looping): a worker killed mid-round costs that
round once more. Every
round is a pure function of ``(seed, i)`` and is written under its own index (atomically, see
:mod:`grasp_mars.data.writer`), so a retried round is recorded exactly once. An exception a
round raises is not retried: it stops the run on the driver, with the worker's traceback.

The ``ray`` package is imported only when ``--backend=ray`` is chosen.
"""

from __future__ import annotations

import atexit
import itertools
import os
import socket
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from urllib.parse import urlparse

from grasp_mars.io import UserError

WRITERS = ("auto", "workers", "driver")
RAY_CLIENT_PORT = 10001
"""The Ray Client server's port on a head node (``ray://HOST`` means ``ray://HOST:10001``)."""


@dataclass
class RayConfig:
    """Where the Ray backend runs (read with --backend=ray)."""

    address: str | None = None
    """The Ray cluster to join, unset (start a local Ray instance for this run) | auto (the
    cluster `ray start --head` made on this machine) | HOST:PORT (a head node's GCS address)
    | ray://HOST:10001 (Ray Client). Workers there need grasp_mars installed."""
    writer: str = "auto"
    """Who writes finished rounds into output_dir, workers (each its own, output_dir is on a
    disk they all share) | driver (rounds come back through Ray's object store and the driver
    writes them) | auto (a worker writes if it sees a file the driver put in output_dir)."""
    round_retries: int = 3
    """How many times a round is run again after its worker died mid-round (killed, its node
    lost); -1 retries without limit. A worker is always restarted for the other rounds."""

    def validate(self) -> None:
        if self.round_retries < -1:
            raise UserError(f"ray.round_retries must be >= -1, got {self.round_retries}")
        if self.writer not in WRITERS:
            raise UserError(f"ray.writer must be one of {', '.join(WRITERS)}, got {self.writer!r}")
        if self.address is not None and self.address != "auto":
            host_port(self.address)


def host_port(address: str) -> tuple[str, int]:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``; a one-line error otherwise."""
    url = urlparse(address if "://" in address else f"tcp://{address}")
    try:
        host, port = url.hostname, url.port
    except ValueError:
        host, port = None, None
    if url.scheme == "ray" and port is None:
        port = RAY_CLIENT_PORT
    if url.scheme not in ("tcp", "ray") or not host or port is None:
        raise UserError(
            f"ray.address {address!r} is not auto, HOST:PORT or ray://HOST:PORT "
            "(leave it unset to start a local Ray instance)"
        )
    return host, port


CONNECT_TIMEOUT_S = 5.0
"""How long the driver tries to open a TCP connection to an explicit address before it says the
cluster cannot be reached (Ray itself would keep retrying for a minute or more)."""

_actors: list = []
_setups = itertools.count()


class RoundWorker:
    """A Ray actor that runs rounds: ``init(*init_args)`` once per run, then ``task(i)``."""

    def __init__(self) -> None:
        self.setup_id = None
        self.task = None
        self.state = None

    def run(self, setup: tuple, index: int):
        import ray

        setup_id, (setup_ref,) = setup  # the ref is nested: fetched once per actor and run
        if self.setup_id != setup_id:
            close = getattr(self.state, "close", None)
            if close is not None:  # the last run's cell: closed, and let go
                close()
                atexit.unregister(close)
            init, init_args, self.task = ray.get(setup_ref)
            self.state = init(*init_args)
            self.setup_id = setup_id
        return self.task(index)


def _check_reachable(address: str) -> None:
    """A one-line error for an address nothing listens on (``HOST:PORT`` or ``ray://HOST:PORT``)."""
    try:
        socket.create_connection(host_port(address), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as e:
        raise UserError(
            f"cannot reach the Ray cluster at {address}: {e.strerror or e} "
            "(is `ray start --head` running there, and the port open?)"
        ) from None


def connect(cfg: RayConfig, workers: int) -> None:
    """Start a local Ray instance (``ray.address`` unset) or join the cluster at the address;
    a one-line UserError when that fails."""
    import ray

    common = dict(logging_level="WARNING", log_to_driver=False, include_dashboard=False)
    if cfg.address is None:
        # "local": a new instance even if RAY_ADDRESS names a cluster; CPUs for every worker
        ray.init(address="local", num_cpus=max(os.cpu_count() or 1, workers), **common)
        return
    if cfg.address != "auto":
        _check_reachable(cfg.address)
    if cfg.address.startswith("ray://"):
        common.pop("include_dashboard")
    try:
        ray.init(address=cfg.address, **common)
    except ConnectionError:
        if cfg.address != "auto":
            raise UserError(f"cannot reach the Ray cluster at {cfg.address}") from None
        raise UserError(
            "--ray.address=auto: no Ray cluster runs on this machine (start one with "
            "`ray start --head`, or leave ray.address unset for a local instance)"
        ) from None
    except Exception as e:  # something listens there, but not a Ray of this version
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UserError(f"cannot join the Ray cluster at {cfg.address}: {first}") from None
    cpus = ray.cluster_resources().get("CPU", 0)
    if cpus < workers:
        print(
            f"warning: {workers} workers need {workers} CPUs and the cluster has {cpus:g}; "
            "rounds go to the workers that start, the others join when CPUs free up"
        )


def shutdown() -> None:
    import ray

    _actors.clear()
    ray.shutdown()


@contextmanager
def session(cfg: RayConfig, workers: int):
    """Ray for the duration of the block: the instance already up in this process (kept), or a
    new connection that is closed afterwards (and a local instance stopped)."""
    import ray

    if ray.is_initialized():
        yield
        return
    try:
        connect(cfg, workers)
        yield
    finally:
        if ray.is_initialized():
            shutdown()


def actors(workers: int) -> list:
    """``workers`` round actors of this session (made once, then reused). Actors beyond
    ``workers`` are stopped, not kept: one still waiting for a CPU (a run with more workers than
    the cluster has CPUs made it) would otherwise take the CPU a restarting actor of this pool
    needs, and a later run could be given two actors that never start while the CPUs sit with
    idle ones behind them in the cache."""
    import ray

    if _actors and not ray.is_initialized():
        _actors.clear()
    for extra in _actors[workers:]:
        ray.kill(extra, no_restart=True)
    del _actors[workers:]
    if len(_actors) < workers:
        actor_class = ray.remote(num_cpus=1, max_restarts=-1)(RoundWorker)
        _actors.extend(actor_class.remote() for _ in range(workers - len(_actors)))
    return _actors[:workers]


class _Dispatch:
    """One :func:`map_rounds` run's bookkeeping: the rounds left, the rounds in flight on each
    actor, the actors still starting (a ready probe each) and those left idle."""

    def __init__(self, indices: list[int], setup, retries: int, lost_hint: str):
        self.todo = deque(indices)
        self.setup, self.retries, self.lost_hint = setup, retries, lost_hint
        self.deaths: dict[int, int] = {}
        self.in_flight: dict = {}  # object ref -> (actor, index)
        self.starting: dict = {}  # ready probe -> actor
        self.idle: list = []  # started, nothing left to give them (until a round comes back)

    def busy(self) -> bool:
        return bool(self.in_flight or (self.starting and self.todo))  # idle: todo is empty

    def probe(self, actor) -> None:
        self.starting[actor.__ray_ready__.remote()] = actor

    def submit(self, actor) -> None:
        if self.todo:
            index = self.todo.popleft()
            self.in_flight[actor.run.remote(self.setup, index)] = (actor, index)
        else:
            self.idle.append(actor)

    def _lost(self, what: str) -> UserError:
        return UserError(what + (f" ({self.lost_hint})" if self.lost_hint else ""))

    def started(self, ref) -> None:
        """A ready probe came back: the actor takes a round, is asked again while it restarts,
        or is dropped when it died for good."""
        import ray

        actor = self.starting.pop(ref)
        try:
            ray.get(ref)
        except ray.exceptions.ActorUnavailableError:  # restarting: ask again
            time.sleep(0.1)
            self.probe(actor)
            return
        except ray.exceptions.ActorDiedError:  # gone for good
            _actors.remove(actor)
            if not self.in_flight and not self.starting:
                raise self._lost("every Ray worker died and none restarts") from None
            return
        self.submit(actor)

    def finished(self, ref):
        """A round came back: (index, result), or None when its worker died and the round
        went back to the front of the queue."""
        import ray

        actor, index = self.in_flight.pop(ref)
        try:
            result = ray.get(ref)
        except ray.exceptions.RayTaskError as e:
            if isinstance(e.cause, UserError):  # a one-line error stays one line
                raise e.cause from None
            raise  # anything else with the worker's traceback
        except ray.exceptions.RayActorError as e:
            self.deaths[index] = self.deaths.get(index, 0) + 1
            if self.retries != -1 and self.deaths[index] > self.retries:
                reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
                n = self.deaths[index]
                tries = "once" if n == 1 else f"{n} times"
                raise self._lost(
                    f"round {index}: its Ray worker died {tries}, the last time: {reason}"
                ) from None
            self.todo.appendleft(index)
            self.probe(actor)  # takes rounds again when restarted
            if self.idle:  # or a free worker takes this one now
                self.submit(self.idle.pop())
            return None
        self.submit(actor)
        return index, result

    def stop(self) -> None:
        """Stop the rounds still running (an early stop: they must not go on writing into
        this run), with their actors."""
        import ray

        for actor in {id(a): a for a, _ in self.in_flight.values()}.values():
            ray.kill(actor, no_restart=True)
            if actor in _actors:
                _actors.remove(actor)


def map_rounds(
    indices: list[int],
    workers: int,
    init,
    init_args: tuple,
    task,
    retries: int = 3,
    ordered: bool = True,
    lost_hint: str = "",
):
    """``task(i)`` per index on the session's actors: one round in flight per actor that has
    started (an actor still waiting for a CPU gets none), the next round to whichever is free.
    Results are yielded in index order (``ordered``) or as they finish.

    A round whose worker dies goes back to the front of the queue, up to ``retries`` times
    (-1 without limit), and its actor takes rounds again once Ray has restarted it; after that
    the run stops with a one-line error ending in ``lost_hint``. (Counted here, not with Ray's
    ``max_task_retries``: Ray also spends a retry on each call that reaches an actor while it
    restarts, so three retries could be gone within a second of one death.) Rounds still
    running when the run stops (an error, or the caller closing the generator) are stopped
    with their actors."""
    import ray

    pool = actors(min(workers, len(indices)))
    setup = (next(_setups), (ray.put((init, init_args, task)),))
    run = _Dispatch(indices, setup, retries, lost_hint)
    for actor in pool:
        run.probe(actor)
    done: dict = {}
    waiting = iter(indices)
    next_index = next(waiting, None)
    try:
        while run.busy():
            (ref,), _ = ray.wait([*run.in_flight, *run.starting], num_returns=1)
            if ref in run.starting:
                run.started(ref)
                continue
            finished = run.finished(ref)
            if finished is None:
                continue
            if not ordered:
                yield finished[1]
                continue
            done[finished[0]] = finished[1]
            while next_index is not None and next_index in done:
                yield done.pop(next_index)
                next_index = next(waiting, None)
    finally:
        run.stop()
