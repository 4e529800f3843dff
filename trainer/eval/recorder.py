"""Per-env series of each env's first episode in a batched rollout (envs that finish keep stepping, ignored)."""

from __future__ import annotations

import numpy as np
import torch


def first_reasons(termination: dict[str, torch.Tensor], num_envs: int) -> list[str]:
    """Per env, the name of the first termination (in the env's order) that fired this tick, or ``""``."""
    reasons = [""] * num_envs
    for name, flags in termination.items():
        for i in flags.nonzero().squeeze(-1).tolist():
            reasons[i] = reasons[i] or name
    return reasons


class FirstEpisodeRecorder:
    """Collects per-tick values of every env until its first episode ends.

    Call :meth:`record` once per tick with (N, ...) arrays, then :meth:`end` with that tick's done flags. A tick is
    recorded only for envs still in their first episode; the tick that ends an episode is recorded.
    """

    def __init__(self, num_envs: int):
        self.num_envs = num_envs
        self.active = np.ones(num_envs, bool)
        self.terminated = np.zeros(num_envs, bool)
        self.reason = [""] * num_envs
        self._ticks: list[dict[str, np.ndarray]] = []
        self._alive: list[np.ndarray] = []

    @property
    def all_done(self) -> bool:
        return not self.active.any()

    def record(self, **values: np.ndarray) -> None:
        for k, v in values.items():
            if np.shape(v)[:1] != (self.num_envs,):
                raise ValueError(f"{k}: expected ({self.num_envs}, ...) values, got {np.shape(v)}")
        self._ticks.append({k: np.asarray(v, float).copy() for k, v in values.items()})
        self._alive.append(self.active.copy())

    def end(self, done: np.ndarray, terminated: np.ndarray, reasons: list[str]) -> None:
        """Close the episodes of active envs with ``done``; ``terminated`` marks failures, ``reasons`` why."""
        closing = self.active & np.asarray(done, bool)
        for i in np.flatnonzero(closing):
            self.terminated[i] = bool(terminated[i])
            self.reason[i] = reasons[i] if terminated[i] else ""
        self.active &= ~closing

    def series(self, env: int, key: str) -> np.ndarray:
        """The recorded values of ``key`` for ``env``'s first episode, one (row) per tick it lived."""
        if not self._ticks:
            return np.zeros(0)
        values = np.stack([t[key][env] for t in self._ticks])
        alive = np.stack([a[env] for a in self._alive])
        return values[alive]
