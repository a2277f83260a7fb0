"""Where rounds run (``grasp-mars-generate``, ``grasp-mars-eval``, the demo and reproduce):
local forked processes (``--backend=local``, the default) or Ray actors (``--backend=ray``, one
machine or a cluster; :mod:`grasp_mars.rollout.ray_backend`). :class:`RunnerConfig` is the one
config of it (``--workers``, ``--backend``, ``--ray.*``), the base of every command config that
runs rounds; :func:`run_rounds` the one function that runs them on workers.

Round ``i`` draws everything from ``(seed, i)``, so what the workers produce does not depend on
the backend, on how many workers there are or on which one ran a round. Either backend assigns
rounds dynamically (a free worker takes the next one) and hands results back in round order,
or as they finish (generation: its shards are merged in round order anyway).

A worker is set up by ``init(*init_args)`` (its own cell and policy) and runs ``task(i)`` per
round; both are module-level functions, so a Ray worker on another machine imports them.
"""

from __future__ import annotations

import atexit
import os
import secrets
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.io import UserError
from grasp_mars.rollout import ray_backend
from grasp_mars.rollout.ray_backend import RayConfig

START_METHOD = "fork"
"""Local workers are forked, which saves each of them re-importing torch and lerobot (~5 s of a
short run); each makes its own physics client and limits torch to one thread."""

BACKENDS = ("local", "ray")
PROBE_PREFIX = ".grasp_mars_probe_"


@dataclass
class RunnerConfig:
    """Where a command's rounds run: the base of every config that runs rounds, so each has
    the same --workers, --backend and --ray.* flags."""

    workers: int = 1
    """Workers running rounds in parallel, each with its own simulator and policy (local
    processes, or Ray workers with --backend=ray); what the rounds produce does not depend on
    it."""
    backend: str = "local"
    """local (forked processes on this machine) | ray (Ray actors, here or on a cluster; see
    --ray.*). What the rounds produce does not depend on it."""
    ray: RayConfig = field(default_factory=RayConfig)

    def validate_runner(self) -> None:
        if self.backend not in BACKENDS:
            raise UserError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.workers < 1:
            raise UserError(f"workers must be >= 1, got {self.workers}")
        self.ray.validate()


RUNNER_FIELDS = ("workers", "backend", "ray")
"""The fields of :class:`RunnerConfig`: where a run runs, never part of what it produces."""


def fork_pool(workers: int, initializer, initargs: tuple) -> ProcessPoolExecutor:
    """``workers`` forked processes that die with this one, each running
    ``initializer(*initargs)`` first."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context(START_METHOD),
        initializer=_local_worker,
        initargs=(initializer, initargs),
    )


def _local_worker(initializer, initargs: tuple) -> None:
    die_with_parent()
    initializer(*initargs)


PR_SET_PDEATHSIG = 1
"""prctl(2)'s option: the signal this process gets when its parent dies."""


def die_with_parent() -> None:
    """On Linux, have the kernel kill this process when its parent (the driver) dies: a
    driver killed with SIGKILL leaves no workers running behind it (``PR_SET_PDEATHSIG``).
    Local workers only: the signal follows the thread that forked, and Ray's workers are
    Ray's to stop."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() == 1:  # the driver died before the line above: nobody to work for
        os._exit(1)


def worker_cell(config: CellConfig) -> GraspCell:
    """A worker's setup: torch on one thread (one core per worker: IK batches are tiny) and its
    own cell, closed when the process exits."""
    import torch

    torch.set_num_threads(1)
    cell = GraspCell(config)
    atexit.register(cell.close)
    return cell


def run_rounds(
    indices: Iterable[int],
    runner: RunnerConfig,
    *,
    init: Callable,
    init_args: tuple,
    task: Callable[[int], object],
    ordered: bool = True,
    lost_hint: str = "",
) -> Iterator:
    """``task(i)`` for every index on ``runner.workers`` workers (at most one per index) of
    ``runner.backend``: in index order, or (``ordered=False``) each as it finishes, so that
    nothing waits behind a slow round. ``lost_hint`` ends the error of a round whose Ray worker
    died too often."""
    indices = list(indices)
    workers = min(runner.workers, len(indices))
    if runner.backend == "ray":
        with ray_backend.session(runner.ray, workers):
            yield from ray_backend.map_rounds(
                indices, workers, init, init_args, task, runner.ray.round_retries, ordered,
                lost_hint,
            )  # fmt: skip
        return
    try:
        with fork_pool(workers, init, init_args) as pool:
            if ordered:
                yield from pool.map(task, indices)
            else:
                for future in as_completed([pool.submit(task, i) for i in indices]):
                    yield future.result()
    except BrokenProcessPool:
        raise UserError(
            "a worker process died while running rounds (killed, or out of memory)"
            + (f"; {lost_hint}" if lost_hint else "")
        ) from None


@contextmanager
def runner_session(runner: RunnerConfig, workers: int | None = None):
    """Keep one Ray instance (and its warm workers) for several runs, e.g. every stage of
    grasp-mars-reproduce; a no-op for the local backend. ``workers`` defaults to
    ``runner.workers``."""
    if runner.backend != "ray":
        yield
        return
    with ray_backend.session(runner.ray, runner.workers if workers is None else workers):
        yield


@contextmanager
def output_probe(output_dir: Path, runner: RunnerConfig):
    """What tells a worker whether it writes into ``output_dir``: ``None`` (it does: local
    workers, or ``ray.writer=workers``) or the path of a file it writes only if it sees
    (``auto``: the driver writes it; ``driver``: nobody does). Removed afterwards."""
    if runner.backend != "ray" or runner.ray.writer == "workers":
        yield None
        return
    probe = output_dir / f"{PROBE_PREFIX}{secrets.token_hex(8)}"
    if runner.ray.writer == "auto":
        probe.write_text("written by the grasp_mars driver; a worker that sees it writes here\n")
    try:
        yield str(probe)
    finally:
        probe.unlink(missing_ok=True)


def remove_stale_probes(output_dir: Path) -> list[str]:
    """Probe files of a run that was killed before it could remove them."""
    stale = sorted(output_dir.glob(f"{PROBE_PREFIX}*"))
    for p in stale:
        p.unlink()
    return [p.name for p in stale]


def sees_output(probe: str | None) -> bool:
    """In a worker: whether it writes to the output folder itself (see :func:`output_probe`)."""
    return probe is None or Path(probe).exists()
