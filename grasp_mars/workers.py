"""Worker processes that run rounds (``grasp-mars-generate --workers``, ``grasp-mars-eval
--workers``): forked, each with its own physics client and torch on one thread.

Round ``i`` draws everything from ``(seed, i)``, so what the workers produce does not depend on
how many there are or which one ran a round.
"""

from __future__ import annotations

import atexit
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from grasp_mars.cell import CellConfig, GraspCell

START_METHOD = "fork"
"""Workers are forked, which saves each of them re-importing torch and lerobot (~5 s of a short
run); each makes its own physics client and limits torch to one thread."""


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
