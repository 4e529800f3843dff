"""Commands: the only way GUI callbacks (and, later, the REST/WebSocket API) change the live session.

Callbacks run on viser's event loop or worker threads; they build a command and :meth:`CommandQueue.put`
it. The studio's main loop drains the queue between control ticks and applies the commands in the order
they were put, so edits from several browser tabs are serialised. No callback touches ``MjData`` or the
policy.
"""

from __future__ import annotations

import itertools
import threading
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Command:
    """Base of every command. ``origin`` names who sent it (a client id, ``"api"``, ``"watcher"``...)."""

    origin: str = field(default="", kw_only=True)


# ---------------------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class SetPlaying(Command):
    playing: bool


@dataclass(frozen=True)
class StepOnce(Command):
    """Advance one control tick (meant for the paused state)."""


@dataclass(frozen=True)
class Reset(Command):
    """Put the robot back in its home pose (or, while replaying, at the clip's current frame)."""


@dataclass(frozen=True)
class SetSpeed(Command):
    speed: float
    """Simulated seconds per wall-clock second."""


@dataclass(frozen=True)
class Push(Command):
    velocity_w: tuple[float, float, float]
    """Velocity impulse (m/s, world frame) added to the pelvis."""


@dataclass(frozen=True)
class SetAutoReset(Command):
    enabled: bool


@dataclass(frozen=True)
class SetFollow(Command):
    """Camera follow: keep the robot centred (shared by every viewer, like the scene)."""

    enabled: bool


# ---------------------------------------------------------------------------------------- keypoints
@dataclass(frozen=True)
class SetMaskMode(Command):
    mode: str
    """One of :data:`anybody_studio.editor.mask_modes.MASK_MODES`."""


@dataclass(frozen=True)
class SetKeypointEnabled(Command):
    name: str
    enabled: bool


@dataclass(frozen=True)
class SetTargetFrame(Command):
    frame: str
    """``"world"`` (fixed) or ``"robot"`` (carried with the robot)."""


@dataclass(frozen=True)
class PlaceTarget(Command):
    """A dragged (or streamed) world position for one keypoint."""

    name: str
    position_w: tuple[float, float, float]
    phase: str = "update"
    """``"start"``, ``"update"`` or ``"end"`` of a drag; ``"update"`` for streams."""


# ------------------------------------------------------------------------------------------- replay
@dataclass(frozen=True)
class LoadMotion(Command):
    """Load a motion of the library (off the loop) and replay it."""

    name: str


@dataclass(frozen=True)
class UploadMotion(Command):
    """An uploaded motion file: check and parse it off the loop, keep it, replay it."""

    file_name: str
    content: bytes = field(repr=False)


@dataclass(frozen=True)
class StartReplay(Command):
    clip: Any
    """A :class:`~anybody_studio.motion.MotionClip` at the control rate (already loaded off the loop)."""
    source: str = ""
    """Where it came from (file name), for display."""


@dataclass(frozen=True)
class StopReplay(Command):
    pass


@dataclass(frozen=True)
class SetReplayOptions(Command):
    """Any field left None keeps its value."""

    mode: str | None = None
    """``"kp"`` (through the keypoint controller) or ``"jc"`` (joint-command mode)."""
    mask_mode: str | None = None
    speed: float | None = None
    loop: bool | None = None


@dataclass(frozen=True)
class SeekReplay(Command):
    time: float
    """Clip time in seconds; the robot is put in the reference state there."""


# ------------------------------------------------------------------------------------------- policy
@dataclass(frozen=True)
class SwapController(Command):
    """Install a loaded controller between two ticks."""

    controller: Any
    label: str
    """Shown to the user (bundle file name)."""


@dataclass(frozen=True)
class LoadBundle(Command):
    """Load a bundle file (off the loop) and swap it in when it is ready."""

    path: str
    label: str = ""


@dataclass(frozen=True)
class SetAutoSwap(Command):
    """Hot-swap new checkpoints automatically as the watcher finds them (otherwise offer them)."""

    enabled: bool


@dataclass(frozen=True)
class Notify(Command):
    """Tell every connected user something (e.g. a background load failed)."""

    title: str
    body: str
    level: str = "info"
    """``"info"``, ``"warning"`` or ``"error"``."""


# --------------------------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class StartJob(Command):
    """Start a training job (``spec``: a :class:`~anybody_studio.server.job_spec.JobSpec`) off the loop."""

    spec: Any


@dataclass(frozen=True)
class StopJob(Command):
    job_id: str
    force: bool = False


@dataclass(frozen=True)
class ResumeJob(Command):
    job_id: str


@dataclass(frozen=True)
class SwapJobBundle(Command):
    """Hot-swap a finished job's final bundle into the live rollout."""

    job_id: str


# ------------------------------------------------------------------------------------------- queue
@dataclass(frozen=True)
class Queued:
    seq: int
    command: Command


class CommandQueue:
    """A thread-safe FIFO of commands with sequence numbers (the order of application)."""

    def __init__(self, max_pending: int = 10_000):
        self._items: deque[Queued] = deque()
        self._lock = threading.Lock()
        self._counter = itertools.count()
        self.max_pending = max_pending
        self.dropped = 0

    def put(self, command: Command) -> int:
        """Append ``command``; returns its sequence number. When full, the oldest drag update is dropped."""
        if not isinstance(command, Command):
            raise TypeError(f"not a Command: {command!r}")
        with self._lock:
            if len(self._items) >= self.max_pending:
                self._drop_one_locked()
            seq = next(self._counter)
            self._items.append(Queued(seq, command))
            return seq

    def _drop_one_locked(self) -> None:
        for i, q in enumerate(self._items):
            if isinstance(q.command, PlaceTarget) and q.command.phase == "update":
                del self._items[i]
                self.dropped += 1
                return
        self._items.popleft()
        self.dropped += 1

    def drain(self) -> list[Command]:
        """Remove and return every pending command, oldest first.

        Consecutive drag updates of the same keypoint collapse to the newest one (only the latest position
        of a drag matters), which keeps a burst of drag events from stalling the loop.
        """
        with self._lock:
            items = list(self._items)
            self._items.clear()
        out: list[Command] = []
        for q in items:
            c = q.command
            prev = out[-1] if out else None
            if (
                isinstance(c, PlaceTarget)
                and c.phase == "update"
                and isinstance(prev, PlaceTarget)
                and prev.phase == "update"
                and prev.name == c.name
            ):
                out[-1] = c
            else:
                out.append(c)
        return out

    def __len__(self) -> int:
        with self._lock:
            return len(self._items)


def as_vec3(v) -> tuple[float, float, float]:
    """Three floats from any array-like (for command fields)."""
    a = np.asarray(v, dtype=float).reshape(3)
    return float(a[0]), float(a[1]), float(a[2])
