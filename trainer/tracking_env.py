"""The motion-tracking environment of stage 1 (and the base of stages 2-3): N G1s following reference clips.

One control tick: PD targets from the action, 4 physics steps, rewards against the reference at the next
frame, terminations, resets with reference state initialisation (RSI), then observations from the one
observation builder (:class:`anybody_studio.policy.obs.ObservationBuilder`).
"""

from __future__ import annotations

import dataclasses

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anybody_studio.policy import layout as L
from anybody_studio.policy.obs import KeypointWindow, ObservationBuilder, Observations, ReferenceFrame
from anybody_studio.policy.rotations import quat_apply_inverse, quat_from_axis_angle, quat_mul, quat_normalize
from anybody_studio.robot import facts as F
from anybody_studio.sim.base import PhysicsBackend
from anybody_studio.sim.state import RobotState
from trainer.config import EnvConfig
from trainer.critic_obs import critic_observation
from trainer.domain_rand import DomainRandomizer, make_backend
from trainer.motion_library import MotionLibrary, ReferenceFrames, SegmentSampler
from trainer.reference_clock import ReferenceClock
from trainer.rewards import Pose, penalty_costs, total_reward, tracking_errors
from trainer.terminations import terminations

ANCHOR_ID = F.body_index(F.ANCHOR_BODY)
KP5_IDS = list(F.KP5_BODY_IDS)


def reference_frame(ref: ReferenceFrames) -> ReferenceFrame:
    """The observation builder's view of a batch of reference frames."""
    return ReferenceFrame(
        joint_pos=ref.joint_pos,
        joint_vel=ref.joint_vel,
        anchor_pos_w=ref.body_pos_w[:, ANCHOR_ID],
        anchor_quat_w=ref.body_quat_w[:, ANCHOR_ID],
        root_lin_vel_w=ref.root_lin_vel_w,
    )


def stand_still(ref: ReferenceFrames, still: torch.Tensor) -> ReferenceFrames:
    """``ref`` with every velocity zeroed where ``still`` (N,) is set (a held reference)."""
    if not still.any():
        return ref
    moving = (~still).float()

    def zero(v: torch.Tensor) -> torch.Tensor:
        return v * moving.view(-1, *([1] * (v.dim() - 1)))

    return dataclasses.replace(
        ref,
        root_lin_vel_w=zero(ref.root_lin_vel_w),
        root_ang_vel_w=zero(ref.root_ang_vel_w),
        joint_vel=zero(ref.joint_vel),
        body_lin_vel_w=zero(ref.body_lin_vel_w),
        body_ang_vel_w=zero(ref.body_ang_vel_w),
    )


def _pose(x) -> Pose:
    return Pose(x.body_pos_w, x.body_quat_w, x.body_lin_vel_w, x.body_ang_vel_w, x.joint_pos)


class TrackingEnv(VecEnv):
    """Vectorised tracking env on a :class:`PhysicsBackend` (rsl_rl ``VecEnv``)."""

    def __init__(
        self,
        cfg: EnvConfig,
        motions: MotionLibrary,
        seed: int = 0,
        device: str = "cpu",
        backend: PhysicsBackend | None = None,
    ):
        self.cfg = cfg
        self.num_envs = cfg.num_envs
        self.num_actions = F.NUM_JOINTS
        self.device = torch.device(device)
        self.dt = F.CONTROL_DT
        self.max_episode_length = int(round(cfg.episode_length_s / self.dt))
        self.motions = motions
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.backend = backend or make_backend(cfg, seed, device)
        self.randomizer = DomainRandomizer(cfg.domain_rand, self.backend, self.generator, self.dt)
        self.sampler = SegmentSampler(
            motions,
            round(cfg.sampling_bin_s / self.dt),
            cfg.sampling_uniform,
            cfg.sampling_decay,
            self.generator,
            cfg.sampling_power,
        )
        n = self.num_envs
        self.clock = ReferenceClock(
            n,
            motions.quasi_static_rows(cfg.hold_max_speed),
            self.dt,
            self.generator,
            cfg.hold_fraction,
            cfg.hold_after_s,
            cfg.hold_duration_s,
        )
        self.builder = ObservationBuilder(n, device=self.device)
        self.default_joint_pos = self.randomizer.default_joint_pos(n).to(self.device)
        self.builder.set_default_joint_pos(self.default_joint_pos)
        self.action_scale = torch.as_tensor(F.ACTION_SCALE, dtype=torch.float32, device=self.device)
        self.clip = torch.zeros(n, dtype=torch.long, device=self.device)
        self.frame = torch.zeros(n, dtype=torch.long, device=self.device)
        self.segment = torch.zeros(n, dtype=torch.long, device=self.device)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self.last_action = torch.zeros(n, F.NUM_JOINTS, device=self.device)
        self.episode_return = torch.zeros(n, device=self.device)
        self._kp_offsets = torch.as_tensor(L.KP_OFFSET_TICKS, device=self.device)
        self.kp_visible: torch.Tensor | None = None
        """(N, 5) keypoint mask; when set, observations include the KP5 tokens of the reference window."""
        self.reset_hooks: list = []
        """Callables ``hook(env_ids)`` run after envs are reset (e.g. to draw a new keypoint mask)."""
        self._reference: ReferenceFrames | None = None
        self._reset_envs(torch.arange(n, device=self.device))
        self.state = self.backend.state()
        self.obs = self._observe()

    # -- VecEnv --------------------------------------------------------------------------------
    def get_observations(self) -> TensorDict:
        return self._obs_dict(self.obs)

    def reference(self) -> ReferenceFrames:
        """The reference at the current tick (what the last observation was built against).

        Looked up once per tick and kept until the clock advances or envs are reset.
        """
        if self._reference is None:
            ref = self.motions.frames(self.clip, self.frame)
            if self.clock.enabled:
                ref = stand_still(ref, self.clock.holding(self.episode_length_buf))
            self._reference = ref
        return self._reference

    def pd_targets(self, actions: torch.Tensor) -> torch.Tensor:
        """Joint PD targets of (teacher) actions: residual on the reference joints or on the default pose."""
        base = self.reference().joint_pos if self.cfg.residual_actions else self.default_joint_pos
        return base + self.action_scale * actions

    def absolute_actions(self, actions: torch.Tensor) -> torch.Tensor:
        """The same PD targets expressed as default-relative actions (what a deployed student outputs)."""
        return (self.pd_targets(actions) - self.default_joint_pos) / self.action_scale

    def step(self, actions: torch.Tensor, targets: torch.Tensor | None = None):
        """Advance one control tick. ``targets`` overrides the PD targets (e.g. a student acting absolutely).

        Whatever produced the targets, the env records the executed action in the absolute (default-relative)
        space: that is the "last action" every observation sees and what the action-rate penalty compares.
        """
        actions = actions.to(self.device).clamp(-100.0, 100.0)
        if targets is None:
            targets = self.pd_targets(actions)
        executed = (targets - self.default_joint_pos) / self.action_scale
        self.backend.set_targets(targets)
        self.backend.step(F.CONTROL_DECIMATION)
        state = self.backend.state()
        self.episode_length_buf += 1
        self.frame = self.clock.enter(self.episode_length_buf, lambda f: self.motions.rows(self.clip, f))
        self._reference = None
        ref = self.reference()
        errors = tracking_errors(_pose(state), _pose(ref))
        costs = penalty_costs(
            self.backend.contact_forces().float(),
            executed,
            self.last_action,
            state.joint_pos,
            self.backend.joint_acc().float(),
            self.backend.joint_torques().float(),
            self.cfg.rewards.soft_limit_factor,
        )
        reward, terms = total_reward(self.cfg.rewards, errors, costs, self.dt)
        term = terminations(self.cfg, state.body_pos_w, state.body_quat_w, ref.body_pos_w, ref.body_quat_w)
        terminated = torch.stack(list(term.values())).any(0)
        reward = torch.where(torch.isfinite(reward), reward, torch.zeros_like(reward))
        time_out = (self.frame >= self.motions.length[self.clip] - 1) | (
            self.episode_length_buf >= self.max_episode_length
        )
        time_out &= ~terminated
        done = terminated | time_out
        self.episode_return += reward
        extras = {
            "time_outs": time_out,
            "log": {f"reward/{k}": v.mean() for k, v in terms.items()},
            "termination": {k: v for k, v in term.items()},
            "tracking_error": {k: e.sqrt() for k, e in errors.items() if k in ("anchor_pos", "body_pos", "joint_pos")},
            # this tick's robot state and reference, before any env was reset (evaluation reads the final tick)
            "state": state,
            "reference": ref,
        }
        done_ids = done.nonzero().squeeze(-1)
        extras["episodes"] = {
            "return": self.episode_return[done_ids].clone(),
            "length": self.episode_length_buf[done_ids].clone(),
            "failed": terminated[done_ids].clone(),
        }
        self.sampler.update(self.segment[done_ids], terminated[done_ids])
        self.randomizer.maybe_push(self.num_envs)
        self.last_action = executed.clone()
        if len(done_ids):
            self._reset_envs(done_ids)
        self.state = self.backend.state()
        self.obs = self._observe()
        return self._obs_dict(self.obs), reward, done.long(), extras

    def restart(self, clip: torch.Tensor, frame: torch.Tensor) -> TensorDict:
        """Restart every env ``i`` at ``frame[i]`` of ``clip[i]`` (both (N,) long) and return the observations.

        For evaluation: fixed starts instead of the failure-weighted sampler. RSI noise still applies as
        configured (set the ``rsi_*`` fields of the config to zero for exact reference starts). Envs that end an
        episode later are reset by the sampler as usual.
        """
        ids = torch.arange(self.num_envs, device=self.device)
        self._reset_envs(ids, clip.to(self.device).long(), frame.to(self.device).long())
        self.state = self.backend.state()
        self.obs = self._observe()
        return self._obs_dict(self.obs)

    # -- internals -----------------------------------------------------------------------------
    def keypoint_window(self) -> torch.Tensor:
        """(N, 5, 15, 3) world positions of the reference KP5 bodies at the window offsets (held at clip ends)."""
        frames = self.clock.frame_at(self.episode_length_buf[:, None] + self._kp_offsets[None])
        rows = self.motions.rows(self.clip[:, None], frames)
        return self.motions.body_pos_at_rows(rows, KP5_IDS).permute(0, 2, 1, 3)

    def _observe(self) -> Observations:
        window = None if self.kp_visible is None else KeypointWindow(self.keypoint_window(), self.kp_visible)
        return self.builder.update(
            self.state, self.last_action, reference=reference_frame(self.reference()), keypoints=window
        )

    def _obs_dict(self, obs: Observations) -> TensorDict:
        critic = critic_observation(self.state, self.reference(), self.backend.contact_forces().float())
        groups = {
            "actor": obs.teacher,
            "critic": torch.cat([obs.teacher, critic], -1),
            "jc": obs.jc,
            "proprio": obs.proprio,
        }
        if obs.kp_tokens is not None:
            groups["kp_tokens"], groups["kp_visible"] = obs.kp_tokens, obs.kp_visible
        return TensorDict(groups, batch_size=[self.num_envs], device=self.device)

    def _reset_envs(
        self, ids: torch.Tensor, clip: torch.Tensor | None = None, frame: torch.Tensor | None = None
    ) -> None:
        """Reset ``ids`` at sampled starts, or at the given (clip, frame) starts."""
        sampled = clip is None or frame is None
        if sampled:
            clip, frame, seg = self.sampler.sample(len(ids))
        else:
            seg = self.sampler.segment_of(clip, frame)
        self.clip[ids], self.frame[ids], self.segment[ids] = clip, frame, seg
        self.clock.reset(ids, frame, draw_holds=sampled)
        ref = self.motions.frames(clip, frame)
        qpos, qvel = self._initial_state(ref, ids)
        self.backend.reset(ids, qpos.double(), qvel.double())
        self.builder.reset(ids)
        # as if the robot had been commanded to hold its initial pose
        self.last_action[ids] = (qpos[:, 7:] - self.default_joint_pos[ids]) / self.action_scale
        self.episode_length_buf[ids] = 0
        self._reference = None
        self.episode_return[ids] = 0.0
        self.randomizer.reset_push_timers(ids)
        for hook in self.reset_hooks:
            hook(ids)

    def _initial_state(self, ref: ReferenceFrames, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reference state initialisation with noise, lifted above rough terrain."""
        c, g, m = self.cfg, self.generator, len(ids)

        def u(*shape, scale=1.0):
            return (torch.rand(*shape, generator=g, device=self.device) * 2 - 1) * scale

        pos = ref.root_pos_w.clone()
        pos[:, :2] += u(m, 2, scale=c.rsi_root_pos_noise[0])
        pos[:, 2] += u(m, scale=c.rsi_root_pos_noise[1]).abs() + self.randomizer.terrain_lift(ids)
        rotvec = u(m, 3, scale=c.rsi_root_rot_noise)
        angle = rotvec.norm(dim=-1).clamp_min(1e-9)
        quat = quat_normalize(quat_mul(quat_from_axis_angle(rotvec / angle[:, None], angle), ref.root_quat_w))
        lo = torch.as_tensor(F.JOINT_LOWER, dtype=torch.float32, device=self.device)
        hi = torch.as_tensor(F.JOINT_UPPER, dtype=torch.float32, device=self.device)
        joints = torch.clamp(ref.joint_pos + u(m, F.NUM_JOINTS, scale=c.rsi_joint_noise), lo, hi)
        lin = ref.root_lin_vel_w + u(m, 3, scale=c.rsi_vel_noise)
        ang_b = quat_apply_inverse(quat, ref.root_ang_vel_w + u(m, 3, scale=c.rsi_vel_noise))
        qpos = torch.cat([pos, quat, joints], -1)
        qvel = torch.cat([lin, ang_b, ref.joint_vel], -1)
        return qpos, qvel

    def robot_state(self) -> RobotState:
        return self.state

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close is not None:
            close()
