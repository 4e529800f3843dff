"""Warm starts: a stage begins from an earlier bundle's trained weights (e.g. the shipped ones) instead of from
scratch; optimiser state, critics and schedules start fresh. Used by every stage's ``--init``."""

from __future__ import annotations

import torch

from anybody_studio.policy.bundle import Bundle


def chained_iterations(bundle: Bundle) -> int:
    """Iterations behind ``bundle``, summed over a chain of warm starts."""
    return bundle.iteration + int(bundle.metadata.get("init_iteration", 0))


def warm_start_meta(meta: dict, bundle: Bundle, stage: str, task: str | None = None) -> dict:
    """``meta`` with the iterations behind the ``--init`` bundle; a clear error when the bundle is not of the
    stage (and task) being trained."""
    if bundle.stage != stage:
        raise ValueError(f"--init needs a {stage!r} bundle, got stage {bundle.stage!r}")
    if task is not None and bundle.task != task:
        raise ValueError(f"--init needs a bundle of task {task!r}, got task {bundle.task!r}")
    return {**meta, "init_iteration": chained_iterations(bundle)}


def load_modules(bundle: Bundle, modules: dict[str, torch.nn.Module]) -> None:
    """Load ``bundle``'s weights into ``modules`` (keyed by bundle name); a size mismatch is a ValueError."""
    missing = sorted(set(modules) - set(bundle.weights))
    if missing:
        raise ValueError(f"the --init bundle has no {', '.join(missing)} weights")
    for name, module in modules.items():
        try:
            module.load_state_dict(bundle.weights[name])
        except RuntimeError as e:
            raise ValueError(f"the --init bundle's {name} does not fit this preset's networks: {e}") from e
