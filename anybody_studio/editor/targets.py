"""The user's keypoint targets and how they resolve to world positions the policy can be given.

Each KP5 keypoint is either disabled (not commanded: NaN) or enabled with a target that is stored in one of
two frames:

* ``world``: a fixed point in the world;
* ``robot``: a point in the robot's heading frame (see :class:`~anybody_studio.editor.workspace.RobotPose`),
  carried along as the robot walks and turns.

:meth:`KeypointTargets.resolve` maps the stored targets to the world and clamps them to the workspace. An
enabled keypoint without a stored target (just enabled, or after a reset) takes the robot's current
keypoint position, so enabling a keypoint never makes the robot jump.

Such an adopted wrist target is carried by the torso's target: dragging the torso moves the wrists the user
has not placed by the same offset, as an upper body does when it squats or leans, while the ankles stay where
they are. Pinning both hands in the air while the torso goes down is not what a drag of the torso means, and
the policy (trained on whole-body motions) answers such a pull of the torso by barely moving it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from anybody_studio.editor.workspace import DEFAULT_WORKSPACE, RobotPose, Workspace
from anybody_studio.robot import facts as F

FRAMES = ("world", "robot")
CARRIED_BY_TORSO: tuple[str, ...] = ("left_wrist", "right_wrist")
"""Keypoints whose adopted (not user-placed) targets move with the torso's target."""


@dataclass(frozen=True)
class Resolution:
    """World-frame targets of one control tick, KP5 order."""

    requested_w: np.ndarray
    """(5, 3) the stored targets in the world (NaN rows: disabled)."""
    commanded_w: np.ndarray
    """(5, 3) the targets after workspace clamping, what the policy is given (NaN rows: disabled)."""
    clamped_by: np.ndarray
    """(5,) how far (metres) clamping moved each target; 0 when inside the workspace or disabled."""

    @property
    def enabled(self) -> np.ndarray:
        return ~np.isnan(self.commanded_w[:, 0])


class KeypointTargets:
    """Enable flags, frame and stored target per KP5 keypoint (mutable; one owner thread)."""

    def __init__(self, workspace: Workspace = DEFAULT_WORKSPACE, frame: str = "world"):
        self.workspace = workspace
        self.names: tuple[str, ...] = F.KP5
        self._enabled = np.ones(len(self.names), dtype=bool)
        self._frame = _check_frame(frame)
        self._stored: list[np.ndarray | None] = [None] * len(self.names)
        self._placed = np.zeros(len(self.names), dtype=bool)
        """Whether each stored target was placed by the user (False: adopted from the robot)."""

    # -------------------------------------------------------------------------------------- queries
    @property
    def frame(self) -> str:
        return self._frame

    @property
    def enabled(self) -> tuple[bool, ...]:
        return tuple(bool(e) for e in self._enabled)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"unknown keypoint {name!r}; KP5 is {', '.join(self.names)}") from None

    def has_target(self, name: str) -> bool:
        return self._stored[self.index(name)] is not None

    def placed_by_user(self, name: str) -> bool:
        return bool(self._placed[self.index(name)])

    # ------------------------------------------------------------------------------------ mutations
    def set_enabled(self, name: str, on: bool) -> None:
        """Enable or disable one keypoint; a re-enabled keypoint starts at the robot's current position."""
        i = self.index(name)
        if bool(on) != bool(self._enabled[i]):
            self._stored[i], self._placed[i] = None, False
        self._enabled[i] = bool(on)

    def set_mask(self, flags: Sequence[bool]) -> None:
        """Set all five enable flags (KP5 order)."""
        if len(flags) != len(self.names):
            raise ValueError(f"expected {len(self.names)} flags, got {len(flags)}")
        for name, on in zip(self.names, flags, strict=True):
            self.set_enabled(name, bool(on))

    def place(self, name: str, pos_w, pose: RobotPose) -> None:
        """Store a user-placed world position as ``name``'s target (enabling it), in the current frame.

        Placing the torso carries the adopted wrist targets along (see the module docstring).
        """
        p = np.asarray(pos_w, dtype=float).reshape(3)
        if not np.all(np.isfinite(p)):
            raise ValueError(f"target for {name} is not finite: {p.tolist()}")
        i = self.index(name)
        if name == "torso" and self._stored[i] is not None:
            self._carry_with_torso(p - self.stored_world(i, pose), pose)
        self._store(i, p, pose)
        self._enabled[i], self._placed[i] = True, True

    def _store(self, i: int, pos_w: np.ndarray, pose: RobotPose) -> None:
        self._stored[i] = pos_w.copy() if self._frame == "world" else pose.world_to_heading(pos_w)

    def _carry_with_torso(self, offset_w: np.ndarray, pose: RobotPose) -> None:
        for name in CARRIED_BY_TORSO:
            j = self.index(name)
            if self._enabled[j] and self._stored[j] is not None and not self._placed[j]:
                self._store(j, self.stored_world(j, pose) + offset_w, pose)

    def set_frame(self, frame: str, pose: RobotPose) -> None:
        """Switch between world-fixed and robot-carried targets, keeping every target where it is now."""
        frame = _check_frame(frame)
        if frame == self._frame:
            return
        for i, value in enumerate(self._stored):
            if value is None:
                continue
            self._stored[i] = pose.heading_to_world(value) if frame == "world" else pose.world_to_heading(value)
        self._frame = frame

    def clear(self) -> None:
        """Forget every stored target (enabled keypoints restart at the robot's positions)."""
        self._stored = [None] * len(self.names)
        self._placed[:] = False

    # ----------------------------------------------------------------------------------- resolution
    def stored_world(self, i: int, pose: RobotPose) -> np.ndarray | None:
        value = self._stored[i]
        if value is None:
            return None
        return value.copy() if self._frame == "world" else pose.heading_to_world(value)

    def resolve(self, pose: RobotPose, achieved_w: np.ndarray) -> Resolution:
        """World targets for this tick. ``achieved_w`` (5, 3): the robot's current keypoint positions.

        An enabled keypoint without a stored target adopts its achieved position (stored in the current
        frame), so the result is stable from tick to tick.
        """
        n = len(self.names)
        requested = np.full((n, 3), np.nan)
        commanded = np.full((n, 3), np.nan)
        clamped_by = np.zeros(n)
        for i, name in enumerate(self.names):
            if not self._enabled[i]:
                continue
            if self._stored[i] is None:
                self._store(i, np.asarray(achieved_w[i], dtype=float), pose)
            p = self.stored_world(i, pose)
            requested[i] = p
            commanded[i], clamped_by[i] = self.workspace.clamp(name, p, pose)
        return Resolution(requested, commanded, clamped_by)


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise ValueError(f"unknown target frame {frame!r}; choose one of {', '.join(FRAMES)}")
    return frame
