"""Table-2 success definitions on rollouts (paper section 4.4; ``docs/evaluation.md``).

* Wrist-writing: the commanded POI (right wrist) stays within 5 cm of its target at every tick of the
  trajectory, and the episode is not ended by a fall/failure termination.
* Obstacle-reach: at the end of the episode the POI (right wrist) is within 2 cm of the target, and the robot is
  stable: no fall/failure termination, and the wrist has stayed within 2 cm over the last ``hold_ticks`` ticks
  (0.5 s at 50 Hz), i.e. it is holding the target, not passing through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Tolerances (m) and the reach hold window (control ticks) of the paper's success definitions.
WRITING_TOLERANCE = 0.05
REACH_TOLERANCE = 0.02
REACH_HOLD_TICKS = 25


def _series(poi_err_m) -> np.ndarray:
    err = np.asarray(poi_err_m, float)
    if err.ndim != 1 or len(err) == 0:
        raise ValueError(f"need a non-empty per-tick POI error series, got shape {err.shape}")
    return err


def writing_success(poi_err_m, terminated: bool, tolerance: float = WRITING_TOLERANCE) -> bool:
    """Within ``tolerance`` at every tick (NaN counts as outside) and no failure termination."""
    err = _series(poi_err_m)
    return (not terminated) and bool(np.all(err <= tolerance))


def reach_success(
    poi_err_m, terminated: bool, tolerance: float = REACH_TOLERANCE, hold_ticks: int = REACH_HOLD_TICKS
) -> bool:
    """Within ``tolerance`` at the last tick and over the ``hold_ticks`` before it, and no failure termination.

    An episode shorter than ``hold_ticks`` must hold the target for all of its ticks.
    """
    err = _series(poi_err_m)
    if hold_ticks < 1:
        raise ValueError("hold_ticks must be at least 1")
    return (not terminated) and bool(np.all(err[-hold_ticks:] <= tolerance))


@dataclass(frozen=True)
class TaskEpisode:
    """One evaluated downstream episode."""

    success: bool
    ticks: int
    final_err_cm: float
    """POI error at the last tick (cm)."""
    max_err_cm: float
    """Largest POI error over the episode (cm)."""
    mean_err_cm: float
    terminated: bool
    reason: str = ""
    target_m: tuple[float, float, float] | None = None
    """A reach episode's target in the world frame (m; z is its height above the ground); None for writing."""
    lead_in_max_err_cm: float | None = None
    """Writing: the largest POI error over the lead-in (the move from the wrist's start to the word's first
    point); None for reach or when not known."""
    word_max_err_cm: float | None = None
    """Writing: the largest POI error over the rest (the word's strokes and pen-up moves, then the hold)."""


def _largest_cm(err: np.ndarray) -> float | None:
    if len(err) == 0:
        return None
    return float(100.0 * err.max()) if np.isfinite(err).all() else float("inf")


def score_task_episode(
    task: str,
    poi_err_m,
    terminated: bool,
    reason: str = "",
    target_m: tuple[float, float, float] | None = None,
    lead_in_ticks: int | None = None,
) -> TaskEpisode:
    """Success of a ``writing`` or ``reach`` episode from its per-tick POI error (m) and how it ended.

    ``lead_in_ticks`` (writing): how many of the first ticks belong to the lead-in, to report the largest error
    of the lead-in and of the word apart (success still judges every tick)."""
    err = _series(poi_err_m)
    if task == "writing":
        ok = writing_success(err, terminated)
    elif task == "reach":
        ok = reach_success(err, terminated)
    else:
        raise ValueError(f"no table-2 success definition for task {task!r} (writing or reach)")
    finite = err[np.isfinite(err)]
    return TaskEpisode(
        success=ok,
        ticks=len(err),
        final_err_cm=float(100.0 * err[-1]),
        max_err_cm=_largest_cm(err),
        mean_err_cm=float(100.0 * finite.mean()) if len(finite) else float("nan"),
        terminated=bool(terminated),
        reason=reason if terminated else "",
        target_m=None if target_m is None else tuple(float(v) for v in target_m),
        lead_in_max_err_cm=None if lead_in_ticks is None else _largest_cm(err[:lead_in_ticks]),
        word_max_err_cm=None if lead_in_ticks is None else _largest_cm(err[lead_in_ticks:]),
    )
