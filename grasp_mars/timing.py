"""Wall-clock accounting by category (physics, render, ik, ruckig, ...). Imports nothing heavy."""

from __future__ import annotations

import time
from collections import defaultdict
from contextlib import contextmanager


class Timers:
    """Accumulates wall seconds per category; ``with timers("ik"): ...``."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)

    @contextmanager
    def __call__(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0

    def reset(self) -> None:
        self.seconds.clear()

    def snapshot(self) -> dict[str, float]:
        return dict(self.seconds)
