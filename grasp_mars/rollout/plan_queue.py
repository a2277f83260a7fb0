"""The plan queue: waypoints decided ahead and followed across observations.

A policy that follows its plans (the scripted policies' 4-phase plans,
:class:`~grasp_mars.policies.scripted.PlanFollower`; a learned policy with
``--policy.execution=follow``, :class:`~grasp_mars.policies.learned.LearnedPolicy`) appends each
decided plan to the queue; the round loop's feedback counts off the waypoints that ran
(:meth:`PlanQueue.advance`), and every interaction runs the next 16 of what is left
(:meth:`PlanQueue.window`, which holds the last waypoint where the queue is shorter).
"""

from __future__ import annotations

import numpy as np

from grasp_mars.constants import ACTION_DIM, HORIZON


class PlanQueue:
    """``waypoints (n, 5)`` normalised actions queued, of which the first ``done`` ran."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.waypoints = np.zeros((0, ACTION_DIM), dtype=np.float32)
        self.done = 0

    def __len__(self) -> int:
        """Waypoints queued (those that ran included)."""
        return len(self.waypoints)

    @property
    def rest(self) -> np.ndarray:
        """The waypoints still to run."""
        return self.waypoints[self.done :]

    def push(self, seq: np.ndarray) -> None:
        """Queue ``seq (k, 5)`` after what is there."""
        self.waypoints = np.concatenate([self.waypoints, np.asarray(seq, dtype=np.float32)])

    def drop_done(self) -> None:
        """Forget the waypoints that ran (indices into the queue shift by ``done``)."""
        self.waypoints, self.done = self.rest.copy(), 0

    def advance(self, ran: int) -> None:
        """``ran`` more waypoints ran (never past the queue's end)."""
        self.done = min(self.done + int(ran), len(self.waypoints))

    def window(self, hold: np.ndarray | None = None) -> np.ndarray:
        """``(16, 5)`` float32: the next 16 waypoints to run, filled by holding the last queued
        one (``hold`` where nothing is queued)."""
        window = self.rest[:HORIZON]
        if len(window) == HORIZON:
            return window.copy()
        last = self.rest[-1] if len(self.rest) else hold
        if last is None:
            raise ValueError("the plan queue is empty and there is nothing to hold")
        pad = np.repeat(np.asarray(last, dtype=np.float32)[None], HORIZON - len(window), 0)
        return np.concatenate([window, pad]).astype(np.float32)
