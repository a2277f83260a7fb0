"""The Ray backend of :func:`grasp_mars.workers.run_rounds` (``--backend=ray``).

One actor per worker (one CPU each), kept for the whole Ray session and reused by every run in
it (the stages of grasp-mars-reproduce share them): an actor sets itself up for a run the first
time it gets one of its rounds, so a restarted actor sets itself up again before its retried
round. Actors restart without limit (``max_restarts=-1``) and a round whose worker died is run
again, up to ``--ray.round_retries`` times (``max_task_retries``; 3 by default, so a round that
crashes its simulator every time stops the run instead of looping): a worker killed mid-round
costs that round once more. Every
round is a pure function of ``(seed, i)`` and is written under its own index (atomically, see
:mod:`grasp_mars.data.writer`), so a retried round is recorded exactly once. An exception a
round raises is not retried: it stops the run on the driver, with the worker's traceback.

The ``ray`` package is imported only when ``--backend=ray`` is chosen.
"""

from __future__ import annotations

import itertools
import os
import socket
from contextlib import contextmanager
from dataclasses import dataclass
from urllib.parse import urlparse

from grasp_mars.io import UserError

WRITERS = ("auto", "workers", "driver")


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
            if close is not None:
                close()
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
    """Start a local Ray instance (``ray.address`` unset) or join the cluster at the address."""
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
    except ConnectionError as e:
        if cfg.address == "auto":
            raise UserError(
                "--ray.address=auto: no Ray cluster runs on this machine (start one with "
                "`ray start --head`, or leave ray.address unset for a local instance)"
            ) from None
        raise UserError(f"cannot reach the Ray cluster at {cfg.address}: {e}") from None
    cpus = ray.cluster_resources().get("CPU", 0)
    if cpus < workers:
        print(
            f"warning: {workers} workers need {workers} CPUs and the cluster has {cpus:g}; "
            "the others wait for the autoscaler or for CPUs to free up"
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
    connect(cfg, workers)
    try:
        yield
    finally:
        shutdown()


def actors(workers: int) -> list:
    """``workers`` round actors of this session (made once, then reused)."""
    import ray

    if _actors and not ray.is_initialized():
        _actors.clear()
    if len(_actors) < workers:
        actor_class = ray.remote(num_cpus=1, max_restarts=-1)(RoundWorker)
        _actors.extend(actor_class.remote() for _ in range(workers - len(_actors)))
    return _actors[:workers]


def run_rounds(indices: list[int], workers: int, init, init_args: tuple, task, retries: int = 3):
    """``task(i)`` per index on the session's actors, one round in flight per actor (a free one
    takes the next round), yielded in index order; a round whose worker dies is run again up to
    ``retries`` times (-1 without limit)."""
    import ray

    pool = actors(min(workers, len(indices)))
    setup = (next(_setups), (ray.put((init, init_args, task)),))
    todo = iter(indices)
    in_flight: dict = {}  # object ref -> (actor, index)

    def submit(actor) -> None:
        index = next(todo, None)
        if index is not None:
            call = actor.run.options(max_task_retries=retries)
            in_flight[call.remote(setup, index)] = (actor, index)

    for actor in pool:
        submit(actor)
    finished: dict = {}
    waiting = iter(indices)
    next_index = next(waiting, None)
    while in_flight:
        (ref,), _ = ray.wait(list(in_flight), num_returns=1)
        actor, index = in_flight.pop(ref)
        try:
            finished[index] = ray.get(ref)
        except ray.exceptions.RayTaskError as e:
            if isinstance(e.cause, UserError):  # a one-line error stays one line
                raise e.cause from None
            raise  # anything else with the worker's traceback
        except ray.exceptions.RayActorError as e:
            reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise UserError(
                f"round {index}: its Ray worker died {retries + 1} time(s), the last one: "
                f"{reason} (finished rounds are kept; grasp-mars-generate --resume=true "
                "records the rest)"
            ) from None
        submit(actor)
        while next_index is not None and next_index in finished:
            yield finished.pop(next_index)
            next_index = next(waiting, None)
