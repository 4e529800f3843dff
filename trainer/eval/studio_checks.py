"""The checks a new user makes in the studio, run headless on the studio's own live session (no browser):

* stand: the default targets (every keypoint held where it was after the reset), no input, for a while: how
  often the robot falls and how far its pelvis wanders;
* drag: one keypoint (a wrist or the torso) dragged by an offset over one second, as a mouse drag sends it
  (PlaceTarget start/update/end), then held: how far the keypoint followed, its final error, falls.

Falls are the session's own (its health check), counted on their first tick; the session resets after each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from anybody_studio.editor.mask_modes import MASK_MODES
from anybody_studio.robot import facts as F
from anybody_studio.robot.model import build_model
from anybody_studio.server import commands as C
from anybody_studio.server.session import LiveSession, SessionConfig

#: (keypoint, offset in metres in the world frame; the robot faces +x after a reset).
DEFAULT_DRAGS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("left_wrist", (0.15, 0.0, 0.15)),
    ("right_wrist", (0.15, 0.0, 0.15)),
    ("right_wrist", (0.10, -0.15, 0.0)),
    ("torso", (0.0, 0.0, -0.10)),
    ("torso", (0.0, 0.0, -0.20)),
    ("torso", (0.10, 0.0, 0.0)),
)


@dataclass(frozen=True)
class StandResult:
    seconds: float
    falls: int
    max_pelvis_drift_m: float
    """Largest horizontal distance of the pelvis from where it started (after the last reset)."""


@dataclass(frozen=True)
class DragResult:
    keypoint: str
    offset_m: tuple[float, float, float]
    falls: int
    followed_m: float | None
    """How far the keypoint moved along the drag direction (the offset's length when it followed fully);
    None after a fall (the reset moved the robot)."""
    final_error_m: float | None
    """Distance from the keypoint to its dragged target at the end of the hold; None after a fall."""


class _FallCounter:
    """A tick listener counting the ticks on which the session's health turns to fallen."""

    def __init__(self):
        self.falls, self._was = 0, False

    def __call__(self, session: LiveSession) -> None:
        if session.fallen and not self._was:
            self.falls += 1
        self._was = session.fallen


def _session(model, make_controller) -> tuple[LiveSession, _FallCounter]:
    session = LiveSession(model, make_controller(), "studio-checks", SessionConfig(auto_reset=True))
    counter = _FallCounter()
    session.tick_listeners.append(counter)
    return session, counter


def _ticks(seconds: float) -> int:
    return int(round(seconds / F.CONTROL_DT))


def check_stand(model, make_controller, seconds: float) -> StandResult:
    session, counter = _session(model, make_controller)
    start, resets, drift = session.data.qpos[:2].copy(), session.resets, 0.0
    for _ in range(_ticks(seconds)):
        session.tick()
        if session.resets != resets:  # measure drift from the new start
            start, resets = session.data.qpos[:2].copy(), session.resets
        drift = max(drift, float(np.linalg.norm(session.data.qpos[:2] - start)))
    return StandResult(seconds, counter.falls, drift)


def check_drag(
    model,
    make_controller,
    keypoint: str,
    offset: Sequence[float],
    settle_s=1.0,
    drag_s=1.0,
    hold_s=3.0,
    mode: str | None = None,
) -> DragResult:
    """Drag ``keypoint`` by ``offset``; ``mode`` picks the mask mode first (default: the session's, full)."""
    if mode is not None and mode not in MASK_MODES:  # the session would only post a notice and keep its mask
        raise ValueError(f"unknown mask mode {mode!r}; choose one of {', '.join(MASK_MODES)}")
    session, counter = _session(model, make_controller)
    if mode is not None:
        session.apply(C.SetMaskMode(mode))
    for _ in range(_ticks(settle_s)):
        session.tick()
    i = F.KP5.index(keypoint)
    start = session.achieved_w()[i]
    offset = np.asarray(offset, dtype=float)
    goal = start + offset
    n = _ticks(drag_s)
    for k in range(n):
        position = start + offset * (k + 1) / n
        session.apply(C.PlaceTarget(keypoint, tuple(position), "start" if k == 0 else "update"))
        session.tick()
    session.apply(C.PlaceTarget(keypoint, tuple(goal), "end"))
    for _ in range(_ticks(hold_s)):
        session.tick()
    if counter.falls:
        return DragResult(keypoint, tuple(offset.tolist()), counter.falls, None, None)
    now = session.achieved_w()[i]
    direction = offset / max(np.linalg.norm(offset), 1e-9)
    return DragResult(keypoint, tuple(offset.tolist()), 0, float((now - start) @ direction),
                      float(np.linalg.norm(now - goal)))  # fmt: skip


def run_studio_checks(make_controller, stand_s: float = 60.0, drags=DEFAULT_DRAGS) -> dict:
    """Every check with fresh sessions of ``make_controller()``; a JSON-ready dict."""
    model = build_model()
    stand = check_stand(model, make_controller, stand_s)
    results = [check_drag(model, make_controller, name, offset) for name, offset in drags]
    return {"stand": asdict(stand), "drags": [asdict(r) for r in results]}


def offset_cm(offset_m) -> str:
    """A drag offset as the reports write it: signed centimetres, world x/y/z (e.g. ``+10/+0/-15``)."""
    return "/".join(f"{v * 100:+.0f}" for v in offset_m)


def studio_markdown(checks: dict, bundle_label: str) -> str:
    s = checks["stand"]
    lines = [
        "# Studio checks (headless live session)",
        "",
        f"Bundle: `{bundle_label}`. Definitions: docs/evaluation.md (studio checks).",
        "",
        f"- Stand, no input, {s['seconds']:.0f} s: {s['falls']} fall(s); pelvis wandered at most "
        f"{s['max_pelvis_drift_m'] * 100:.1f} cm.",
        "",
        "| dragged keypoint | offset (cm, world x/y/z) | followed (cm) | final error (cm) | falls |",
        "|---|---|---|---|---|",
    ]
    for d in checks["drags"]:
        off = offset_cm(d["offset_m"])
        length = float(np.linalg.norm(d["offset_m"])) * 100
        if d["falls"]:
            followed = error = "fell"
        else:
            followed, error = f"{d['followed_m'] * 100:.1f}", f"{d['final_error_m'] * 100:.1f}"
        lines.append(f"| {d['keypoint']} | {off} ({length:.0f}) | {followed} | {error} | {d['falls']} |")
    return "\n".join(lines) + "\n"
