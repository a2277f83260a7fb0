"""Workers that run rounds (``grasp-mars-generate``, ``grasp-mars-eval``): local forked
processes (``--backend=local``, the default) or Ray actors (``--backend=ray``, one machine or a
cluster; :mod:`grasp_mars.ray_backend`).

Round ``i`` draws everything from ``(seed, i)``, so what the workers produce does not depend on
the backend, on how many workers there are or on which one ran a round. Either backend assigns
rounds dynamically (a free worker takes the next one) and hands results back in round order,
or as they finish (generation: its shards are merged in round order anyway).

A worker is set up by ``init(*init_args)`` (its own cell and policy) and runs ``task(i)`` per
round; both are module-level functions, so a Ray worker on another machine imports them.
"""

from __future__ import annotations

import atexit
import secrets
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from multiprocessing import get_context
from pathlib import Path

from grasp_mars import ray_backend
from grasp_mars.cell import CellConfig, GraspCell
from grasp_mars.io import UserError
from grasp_mars.ray_backend import RayConfig

START_METHOD = "fork"
"""Local workers are forked, which saves each of them re-importing torch and lerobot (~5 s of a
short run); each makes its own physics client and limits torch to one thread."""

BACKENDS = ("local", "ray")
PROBE_PREFIX = ".grasp_mars_probe_"


def validate_backend(backend: str, ray: RayConfig, workers: int) -> None:
    if backend not in BACKENDS:
        raise UserError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if workers < 1:
        raise UserError(f"workers must be >= 1, got {workers}")
    ray.validate()


def fork_pool(workers: int, initializer, initargs: tuple) -> ProcessPoolExecutor:
    """``workers`` forked processes, each running ``initializer(*initargs)`` first."""
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context(START_METHOD),
        initializer=initializer,
        initargs=initargs,
    )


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
    *,
    backend: str,
    workers: int,
    ray: RayConfig,
    init: Callable,
    init_args: tuple,
    task: Callable[[int], object],
    ordered: bool = True,
    lost_hint: str = "",
) -> Iterator:
    """``task(i)`` for every index on ``workers`` workers of ``backend``: in index order, or
    (``ordered=False``) each as it finishes, so that nothing waits behind a slow round.
    ``lost_hint`` ends the error of a round whose Ray worker died too often."""
    indices = list(indices)
    if backend == "ray":
        with ray_backend.session(ray, workers):
            yield from ray_backend.run_rounds(
                indices, workers, init, init_args, task, ray.round_retries, ordered, lost_hint
            )
        return
    with fork_pool(min(workers, len(indices)), init, init_args) as pool:
        if ordered:
            yield from pool.map(task, indices)
        else:
            for future in as_completed([pool.submit(task, i) for i in indices]):
                yield future.result()


@contextmanager
def backend_session(backend: str, ray: RayConfig, workers: int):
    """Keep one Ray instance (and its warm workers) for several runs, e.g. every stage of
    grasp-mars-reproduce; a no-op for the local backend."""
    if backend != "ray":
        yield
        return
    with ray_backend.session(ray, workers):
        yield


@contextmanager
def output_probe(output_dir: Path, backend: str, ray: RayConfig):
    """What tells a worker whether it writes into ``output_dir``: ``None`` (it does: local
    workers, or ``ray.writer=workers``) or the path of a file it writes only if it sees
    (``auto``: the driver writes it; ``driver``: nobody does). Removed afterwards."""
    if backend != "ray" or ray.writer == "workers":
        yield None
        return
    probe = output_dir / f"{PROBE_PREFIX}{secrets.token_hex(8)}"
    if ray.writer == "auto":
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
