"""What every evaluation run shares: its seed, batch size, threads and torch device."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class EvalRunConfig:
    seed: int = 0
    """Seed of the envs (and of the bootstrap where a table has one)."""
    batch_size: int = 256
    """Most envs stepped at once."""
    num_threads: int = 0
    """Physics worker threads (0: all cores)."""
    device: str = "cpu"
    """Torch device of the env and the networks."""


@dataclass(frozen=True, kw_only=True)
class BootstrapConfig(EvalRunConfig):
    bootstrap: int = 1000
    """Bootstrap resamples for the confidence intervals."""
    ci_level: float = 0.95
    """Confidence level of the intervals."""
