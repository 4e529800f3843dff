"""Steering scores: many studio drags under chosen mask modes, for picking a checkpoint by how it steers.

The studio checks (:mod:`trainer.eval.studio_checks`) drag three keypoints once each; checkpoints of one run
differ most in how they answer drags of a single wrist, the mode of both stage-3 tasks, and a few drags do not
show it. Here each mode gets every drag of the keypoints it shows: ten per wrist (15-36 cm; forward, up, down,
outwards, across the body and mixes, mirrored for the left wrist) and six for the torso (10-30 cm). A drag of a
keypoint the mode hides would make it a commanded keypoint, so a mode drags only its own.

Per checkpoint and mode: falls, and of the drags that did not fall the mean and worst final error and the mean
share of the offset followed. Checkpoints rank by falls first, then by mean final error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from anybody_studio.editor.mask_modes import FIXED_MASK_MODES
from anybody_studio.robot import facts as F

if TYPE_CHECKING:  # the simulation is imported when a drag runs, so the CLI's defaults load fast
    from trainer.eval.studio_checks import DragResult

#: Right-wrist offsets in metres (world frame; the robot faces +x after a reset); y flips for the left wrist.
WRIST_OFFSETS: tuple[tuple[float, float, float], ...] = (
    (0.15, 0.0, 0.15),
    (0.20, 0.0, 0.0),
    (0.0, 0.0, 0.20),
    (0.0, -0.15, 0.0),
    (0.10, 0.15, 0.0),
    (0.0, 0.0, -0.15),
    (0.25, 0.0, 0.10),
    (0.10, -0.10, 0.25),
    (0.30, 0.0, 0.0),
    (0.35, 0.10, 0.05),
)
TORSO_OFFSETS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, -0.10),
    (0.0, 0.0, -0.20),
    (0.0, 0.0, -0.30),
    (0.10, 0.0, 0.0),
    (-0.10, 0.0, 0.0),
    (0.0, 0.10, 0.0),
)
#: The modes scored when none are named: all keypoints, then each wrist alone (the stage-3 tasks' mode).
DEFAULT_MODES: tuple[str, ...] = ("full", "right-wrist", "left-wrist")


def mode_drags(mode: str) -> list[tuple[str, tuple[float, float, float]]]:
    """The (keypoint, offset) drags of ``mode``: those of its visible wrists and torso, in KP5 order."""
    if mode not in FIXED_MASK_MODES:
        raise ValueError(f"unknown or random mask mode {mode!r}; choose among {', '.join(FIXED_MASK_MODES)}")
    drags = []
    for name, visible in zip(F.KP5, FIXED_MASK_MODES[mode], strict=True):
        if visible and name.endswith("wrist"):
            flip = 1.0 if name == "right_wrist" else -1.0
            drags += [(name, (x, flip * y if y else 0.0, z)) for x, y, z in WRIST_OFFSETS]
        elif visible and name == "torso":
            drags += [(name, offset) for offset in TORSO_OFFSETS]
    if not drags:
        raise ValueError(f"mask mode {mode!r} shows no wrist or torso to drag")
    return drags


@dataclass(frozen=True)
class ModeScore:
    mode: str
    drags: int
    falls: int
    mean_final_error_m: float | None
    """Mean final error of the drags that did not fall; None when all fell."""
    worst_final_error_m: float | None
    mean_followed_share: float | None
    """Mean of followed distance / offset length over the drags that did not fall."""
    results: tuple[DragResult, ...]


def score_mode(mode: str, results: Sequence[DragResult]) -> ModeScore:
    kept = [r for r in results if not r.falls]
    errors = [r.final_error_m for r in kept]
    shares = [r.followed_m / max(float(np.linalg.norm(r.offset_m)), 1e-9) for r in kept]
    return ModeScore(
        mode, len(results), sum(1 for r in results if r.falls),
        float(np.mean(errors)) if kept else None, float(max(errors)) if kept else None,
        float(np.mean(shares)) if kept else None, tuple(results),
    )  # fmt: skip


def steer(make_controller: Callable, modes: Sequence[str] = DEFAULT_MODES, model=None, **timing) -> list[ModeScore]:
    """Every drag of every mode, each on a fresh session of ``make_controller()``.

    ``timing`` passes ``settle_s``, ``drag_s`` and ``hold_s`` on to :func:`check_drag` (defaults 1, 1, 3 s).
    """
    from anybody_studio.robot.model import build_model
    from trainer.eval.studio_checks import check_drag

    plans = [(mode, mode_drags(mode)) for mode in modes]  # refuse a bad mode before any simulation
    model = model if model is not None else build_model()
    return [
        score_mode(mode, [check_drag(model, make_controller, k, o, mode=mode, **timing) for k, o in drags])
        for mode, drags in plans
    ]


def rank(scores: dict[str, list[ModeScore]]) -> list[str]:
    """Checkpoint labels, best first: fewest falls over all modes, then the lowest mean final error."""

    def key(label: str):
        rows = scores[label]
        errors = [s.mean_final_error_m for s in rows if s.mean_final_error_m is not None]
        return sum(s.falls for s in rows), float(np.mean(errors)) if errors else float("inf")

    return sorted(scores, key=key)


def steering_json(scores: dict[str, list[ModeScore]], header: dict) -> dict:
    return {**header, "ranking": rank(scores), "checkpoints": {k: [asdict(s) for s in v] for k, v in scores.items()}}


def _cm(value: float | None) -> str:
    return "--" if value is None else f"{value * 100:.1f}"


def steering_markdown(scores: dict[str, list[ModeScore]]) -> str:
    from trainer.eval.studio_checks import offset_cm

    labels = list(scores)  # in the order given: #1, #2, ...
    modes = [s.mode for s in scores[labels[0]]]
    lines = [
        "# Steering (studio drags per mask mode, headless)",
        "",
        "Per mode: falls of the drags; mean / worst final error (cm) and mean share of the offset followed of "
        "the drags that did not fall. Best first (fewest falls, then mean error). Definitions: "
        "docs/evaluation.md (steering).",
        "",
        "| rank | # | checkpoint | " + " | ".join(f"{m}: falls | err. mean / worst | followed" for m in modes) + " |",
        "|---|---|---|" + "---|---|---|" * len(modes),
    ]
    for place, label in enumerate(rank(scores), 1):
        cells = []
        for s in scores[label]:
            share = "--" if s.mean_followed_share is None else f"{s.mean_followed_share:.2f}"
            cells += [f"{s.falls} / {s.drags}", f"{_cm(s.mean_final_error_m)} / {_cm(s.worst_final_error_m)}", share]
        lines.append(f"| {place} | {labels.index(label) + 1} | `{label}` | " + " | ".join(cells) + " |")
    columns = " | ".join(f"#{n}" for n in range(1, len(labels) + 1))
    lines += [
        "",
        "## Final error per drag (cm; F: fell)",
        "",
        f"| mode | keypoint | offset (cm, world x/y/z) | {columns} |",
        "|---|---|---|" + "---|" * len(labels),
    ]
    for m, mode in enumerate(modes):
        for d, first in enumerate(scores[labels[0]][m].results):
            offset = offset_cm(first.offset_m)
            cells = []
            for label in labels:
                r = scores[label][m].results[d]
                cells.append("F" if r.falls else f"{r.final_error_m * 100:.0f}")
            lines.append(f"| {mode} | {first.keypoint} | {offset} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
