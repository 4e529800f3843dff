"""The live session: one simulated G1 under the keypoint controller, changed only through commands (no viser).

:meth:`LiveSession.apply` handles one :mod:`~anybody_studio.server.commands` command; :meth:`LiveSession.tick`
advances one control tick (policy + 4 physics steps). Both run on the studio's main loop thread, never in a
GUI callback. What happened that a user should hear about is queued as :class:`Notice` for the app to show.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np
import torch

from anybody_studio.editor.health import Health, HealthCriteria, assess
from anybody_studio.editor.mask_modes import MASK_MODES, mask_for_mode, mode_of_mask
from anybody_studio.editor.targets import KeypointTargets, Resolution
from anybody_studio.editor.workspace import DEFAULT_WORKSPACE, RobotPose, Workspace
from anybody_studio.policy.targets import LiveTarget
from anybody_studio.robot import facts as F
from anybody_studio.server import commands as C
from anybody_studio.server.replay_run import ReplayOptions, ReplayRun
from anybody_studio.sim.cpu_backend import CpuBackend
from anybody_studio.sim.stability import step_blew_up

log = logging.getLogger("anybody_studio.studio")

KP5_INDEX = np.array(F.KP5_BODY_IDS)
ANCHOR_INDEX = F.body_index(F.ANCHOR_BODY)
SPEEDS = (0.1, 0.25, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class Notice:
    title: str
    body: str
    level: str = "info"


class TargetOverride(Protocol):
    """Targets that replace the dragged ones while :attr:`active` (read on the main loop thread)."""

    active: bool
    mask: tuple[bool, ...]

    def source(self): ...


@dataclass(frozen=True)
class SessionConfig:
    """Behaviour of the live session."""

    auto_reset: bool = True
    """Reset the robot automatically after a fall (otherwise it waits for a click on Reset)."""
    fall_reset_delay: float = 1.0
    """Simulated seconds a fall is shown before the automatic reset."""
    max_push: float = 3.0
    """Largest accepted push impulse (m/s)."""
    seed: int = 0
    """Seed of the random mask mode."""


class LiveSession:
    """Owns the physics, the controller, the targets and the replay; the only writer of all of them."""

    def __init__(
        self,
        model: mujoco.MjModel,
        controller,
        controller_label: str,
        config: SessionConfig = SessionConfig(),
        workspace: Workspace = DEFAULT_WORKSPACE,
        health: HealthCriteria = HealthCriteria(),
    ):
        self.model = model
        self.backend = CpuBackend(model, num_envs=1, num_threads=1)
        self.controller = controller
        self.controller_label = controller_label
        self.config = config
        self.health_criteria = health
        self.rng = np.random.default_rng(config.seed)
        self.targets = KeypointTargets(workspace)
        self.live_source = LiveTarget()
        self.mask_mode = "full"
        self.playing = True
        self.speed = 1.0
        self.auto_reset = config.auto_reset
        self.follow = True
        self.sim_time = 0.0
        self.ticks = 0
        self.resets = 0
        self.replay: ReplayRun | None = None
        self.replay_options = ReplayOptions()
        self.notices: deque[Notice] = deque(maxlen=50)
        self.health = Health(False, False, "")
        self._fallen_since: float | None = None
        self.resolution: Resolution | None = None
        self.commanded_w = np.full((len(F.KP5), 3), np.nan)
        self.tracking_error_m = np.full(len(F.KP5), np.nan)
        """(5,) distance from each commanded target to the robot's keypoint after the last tick (NaN: off)."""
        self.version = 0
        """Bumped by every applied command (views use it to know when to refresh their controls)."""
        self.target_override = None
        """A :class:`TargetOverride` (the editor's policy playback): while it is active, its targets drive the
        controller instead of the dragged ones."""
        self.tick_listeners: list = []
        """``f(session)`` called after every control tick (e.g. recording a drag into keyframes)."""
        self._handlers = {
            C.SetPlaying: self._on_set_playing,
            C.StepOnce: lambda c: self.tick(),
            C.Reset: lambda c: self.reset("reset"),
            C.SetSpeed: self._on_set_speed,
            C.Push: self._on_push,
            C.SetAutoReset: lambda c: setattr(self, "auto_reset", bool(c.enabled)),
            C.SetFollow: lambda c: setattr(self, "follow", bool(c.enabled)),
            C.SetMaskMode: self._on_set_mask_mode,
            C.SetKeypointEnabled: self._on_set_keypoint_enabled,
            C.SetTargetFrame: lambda c: self.targets.set_frame(c.frame, self.pose()),
            C.PlaceTarget: self._on_place_target,
            C.StartReplay: self._on_start_replay,
            C.StopReplay: self._on_stop_replay,
            C.SetReplayOptions: self._on_set_replay_options,
            C.SeekReplay: self._on_seek_replay,
            C.SwapController: self._on_swap_controller,
            C.Notify: lambda c: self.notify(c.title, c.body, c.level),
        }
        self.reset("start", announce=False)

    # ------------------------------------------------------------------------------------------ reads
    @property
    def data(self) -> mujoco.MjData:
        """The robot's ``MjData`` (read-only for views; kinematics are current after every tick)."""
        return self.backend.datas[0]

    def state(self):
        return self.backend.state()

    def pose(self) -> RobotPose:
        d = self.data
        return RobotPose.from_arrays(d.qpos[:3], d.qpos[3:7], d.xpos[ANCHOR_INDEX + 1])

    def achieved_w(self) -> np.ndarray:
        """(5, 3) the robot's KP5 keypoint positions now."""
        return self.data.xpos[KP5_INDEX + 1].copy()

    @property
    def mask(self) -> tuple[bool, ...]:
        return self.targets.enabled

    @property
    def fallen(self) -> bool:
        return self.health.fallen

    @property
    def overridden(self) -> bool:
        return self.target_override is not None and self.target_override.active

    @property
    def targets_locked(self) -> bool:
        """Targets come from a replayed clip or an authored trajectory, not from the gizmos."""
        return self.replay is not None or self.overridden

    def register(self, command_type: type[C.Command], handler) -> None:
        """Let another main-loop component (policy loader, REST API) handle a command type."""
        self._handlers[command_type] = handler

    def notify(self, title: str, body: str, level: str = "info") -> None:
        self.notices.append(Notice(title, body, level))

    # ---------------------------------------------------------------------------------------- commands
    def apply(self, command: C.Command) -> None:
        """Apply one command. A command that cannot be applied becomes a notice; the session keeps running."""
        handler = self._handlers.get(type(command))
        if handler is None:
            self.notify("Unknown command", type(command).__name__, "error")
            return
        try:
            handler(command)
        except (ValueError, KeyError, TypeError) as e:
            self.notify(f"{type(command).__name__} refused", str(e).strip("'\""), "warning")
        self.version += 1

    def _on_set_playing(self, c: C.SetPlaying) -> None:
        self.playing = bool(c.playing)

    def _on_set_speed(self, c: C.SetSpeed) -> None:
        if not (math.isfinite(c.speed) and 0.01 <= c.speed <= 4.0):
            raise ValueError(f"speed must be between 0.01 and 4, got {c.speed}")
        self.speed = float(c.speed)

    def _on_push(self, c: C.Push) -> None:
        v = np.asarray(c.velocity_w, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError("push velocity must be 3 finite numbers")
        norm = float(np.linalg.norm(v))
        if norm > self.config.max_push:
            v *= self.config.max_push / norm
        self.backend.push(torch.tensor([0]), torch.as_tensor(v[None]))

    def _on_set_mask_mode(self, c: C.SetMaskMode) -> None:
        if c.mode not in MASK_MODES:
            raise ValueError(f"unknown mask mode {c.mode!r}")
        self.targets.set_mask(mask_for_mode(c.mode, self.rng))
        self.mask_mode = c.mode

    def _on_set_keypoint_enabled(self, c: C.SetKeypointEnabled) -> None:
        self.targets.set_enabled(c.name, c.enabled)
        self.mask_mode = mode_of_mask(self.targets.enabled) or "custom"

    def _on_place_target(self, c: C.PlaceTarget) -> None:
        if self.targets_locked:
            return  # targets come from the clip or the authored trajectory
        was_enabled = self.targets.enabled[self.targets.index(c.name)]
        pose = self.pose()
        self.targets.place(c.name, c.position_w, pose)
        if not was_enabled:
            self.mask_mode = mode_of_mask(self.targets.enabled) or "custom"
            self.notify("Keypoint enabled", f"dragging {c.name} made it a commanded keypoint")
        if c.phase == "end":
            _, moved = self.targets.workspace.clamp(c.name, c.position_w, pose)
            if moved > 0:
                self.notify(
                    "Target out of reach",
                    f"{c.name} is commanded {moved * 100:.0f} cm closer, at the edge of its workspace",
                    "warning",
                )

    def _on_start_replay(self, c: C.StartReplay) -> None:
        options = ReplayOptions(**vars(self.replay_options))
        if options.mode == "jc" and not self.supports("jc"):
            options.mode = "kp"
            self.notify("Replay mode", f"{self.controller_label} has no JC policy; replaying in KP mode", "warning")
        self.replay = ReplayRun(c.clip, c.source, options, self.rng)
        self._reset_to_reference()
        self.notify("Replay", f"playing {c.source or c.clip.name} ({c.clip.duration:.1f} s)")

    def _on_stop_replay(self, c: C.StopReplay) -> None:
        if self.replay is not None:
            self.replay = None
            self.reset("replay stopped", announce=False)

    def supports(self, mode: str) -> bool:
        """Whether the running controller has a ``"kp"`` / ``"jc"`` policy."""
        return mode in self.controller.info.get("modes", ("kp",))

    def _on_set_replay_options(self, c: C.SetReplayOptions) -> None:
        if c.mask_mode is not None and c.mask_mode not in MASK_MODES:
            raise ValueError(f"unknown mask mode {c.mask_mode!r}")
        if c.mode == "jc" and not self.supports("jc"):
            raise ValueError(f"{self.controller_label} has no joint-command (JC) policy")
        if self.replay is not None:
            mode_changed = c.mode is not None and c.mode != self.replay.options.mode
            self.replay.set_options(c.mode, c.mask_mode, c.speed, c.loop)
            self.replay_options = ReplayOptions(**vars(self.replay.options))
            if mode_changed:
                self._reset_controller()
        else:
            probe = ReplayOptions(**vars(self.replay_options))
            for k in ("mode", "mask_mode", "speed", "loop"):
                if getattr(c, k) is not None:
                    setattr(probe, k, getattr(c, k))
            self.replay_options = probe

    def _on_seek_replay(self, c: C.SeekReplay) -> None:
        if self.replay is None:
            raise ValueError("no clip is being replayed")
        if not math.isfinite(c.time):
            raise ValueError("seek time must be finite")
        self.replay.seek(c.time)
        self._reset_to_reference()

    def _on_swap_controller(self, c: C.SwapController) -> None:
        self.controller = c.controller
        self.controller_label = c.label
        if self.replay is not None and self.replay.options.mode == "jc" and not self.supports("jc"):
            self.replay.set_options(mode="kp")
            self.notify("Replay mode", f"{c.label} has no JC policy; replaying in KP mode", "warning")
        self._reset_controller()
        self.notify("Policy swapped", f"now running {c.label}")

    # ------------------------------------------------------------------------------------------ resets
    def reset(self, why: str, announce: bool = True) -> None:
        """Home pose (or the replay's reference state at the playhead), fresh controller history."""
        if self.replay is not None:
            self._reset_to_reference()
        else:
            qpos = torch.as_tensor(F.home_qpos()[None])
            self.backend.set_targets(torch.as_tensor(F.HOME_JOINT_POS[None]))
            self.backend.reset(torch.tensor([0]), qpos, torch.zeros(1, self.model.nv, dtype=torch.float64))
            self.targets.clear()
            self._reset_controller()
        self.resets += 1
        self._fallen_since = None
        self.health = Health(False, False, "")
        if announce:
            self.notify("Reset", why)

    def _reset_to_reference(self) -> None:
        qpos, qvel = self.replay.reference_state()
        self.backend.set_targets(torch.as_tensor(qpos[7:][None]))
        self.backend.reset(torch.tensor([0]), torch.as_tensor(qpos[None]), torch.as_tensor(qvel[None]))
        self.replay.new_pass()
        self._reset_controller()

    def _reset_controller(self) -> None:
        state = self.backend.state()
        self.controller.reset(state)
        if self.replay is None or self.replay.options.mode == "kp":
            mask = self.replay.mask if self.replay is not None else self.targets.enabled
            self.controller.set_mask(list(mask))

    # -------------------------------------------------------------------------------------------- tick
    def tick(self) -> None:
        """One control tick: targets -> policy -> 4 physics steps -> health check."""
        state = self.backend.state()
        try:
            actions = self._policy_step(state)
        except Exception as e:  # the live loop must survive any controller failure
            log.exception("controller failed")
            self.notify("Policy failed", f"{type(e).__name__}: {e}; resetting", "error")
            self.reset("policy error", announce=False)
            return
        if not torch.isfinite(actions).all():
            self.notify("Policy output NaN", "the controller produced non-finite targets; resetting", "error")
            self.reset("NaN actions", announce=False)
            return
        self.backend.set_targets(actions)
        self.backend.step(F.CONTROL_DECIMATION)
        self.sim_time += F.CONTROL_DT
        self.ticks += 1
        self.tracking_error_m = np.linalg.norm(self.achieved_w() - self.commanded_w, axis=1)
        self._check_health()
        for listener in self.tick_listeners:
            listener(self)

    def _policy_step(self, state) -> torch.Tensor:
        if self.replay is not None:
            run = self.replay
            if run.options.mode == "jc":
                actions = self.controller.act_jc(state, run.clip, run.time)
            else:
                self.controller.set_mask(list(run.mask))
                actions = self.controller.act(state, run.target, run.time)
            self.commanded_w = np.where(np.asarray(run.poi)[:, None], run.reference_keypoints(), np.nan)
            return actions
        if self.overridden:
            source, mask = self.target_override.source(), tuple(self.target_override.mask)
            on = np.asarray(mask)[:, None]
            self.commanded_w = np.where(on, source.sample(np.array([self.sim_time]))[:, 0], np.nan)
            self.resolution = None
            self.controller.set_mask(list(mask))
            return self.controller.act(state, source, self.sim_time)
        res = self.targets.resolve(self.pose(), self.achieved_w())
        self.resolution = res
        self.commanded_w = res.commanded_w
        for i, name in enumerate(F.KP5):
            if res.enabled[i]:
                self.live_source.set(name, res.commanded_w[i])
            else:
                self.live_source.clear(name)
        self.controller.set_mask(list(self.targets.enabled))
        return self.controller.act(state, self.live_source, self.sim_time)

    def _check_health(self) -> None:
        d = self.data
        if step_blew_up(d):  # mujoco already reset the data to qpos0 after a NaN/Inf/huge value
            self.health = Health(False, True, "mujoco found NaN/Inf or huge values")
        else:
            self.health = assess(d.qpos, d.qvel, float(d.xpos[ANCHOR_INDEX + 1, 2]), self.health_criteria)
        if self.replay is not None:
            st = self.backend.state()
            self.replay.record(
                st.body_pos_w[0].double().numpy(),
                st.body_quat_w[0].double().numpy(),
                st.body_lin_vel_w[0].double().numpy(),
                self.health.reason if self.health.fallen else "",
            )
            event = self.replay.advance(F.CONTROL_DT)
            if event == "looped":
                self._reset_to_reference()
            elif event == "ended":
                s = self.replay.metrics.summary()
                self.notify("Replay ended", f"{'success' if s.success else 'failed'}: {s.mean_pos_err_cm:.1f} cm")
        if self.health.diverged:
            self.notify("Simulation diverged", f"{self.health.reason}; the robot was reset", "error")
            self.reset("divergence", announce=False)
            return
        if not self.health.fallen:
            self._fallen_since = None
            return
        if self._fallen_since is None:
            self._fallen_since = self.sim_time
            hint = "resetting" if self.auto_reset else "press Reset"
            self.notify("Robot fell", f"{self.health.reason}; {hint}", "warning")
        elif self.auto_reset and self.sim_time - self._fallen_since >= self.config.fall_reset_delay:
            self.reset("after a fall", announce=False)
