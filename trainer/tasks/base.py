"""The stage-3 environment: the frozen decoder turns the policy's latent into joint targets while a task
generates keypoint targets and rewards (paper appendix C).

Action = latent z (N, 16); the env applies ``a = D(normalize(z), s_p)`` and PD targets ``default + scale * a``.
Observations: the KP5 tokens of the task's target window under the task's pinned mask, proprio, obstacle
boxes (flattened into one "policy" vector, see :mod:`trainer.stage3_policy`), and an asymmetric "critic" vector.
"""

from __future__ import annotations

import abc
import math

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from anybody_studio.editor.mask_modes import FIXED_MASK_MODES
from anybody_studio.policy import layout as L
from anybody_studio.policy.networks import unit
from anybody_studio.policy.obs import KeypointWindow, ObservationBuilder, box_tokens
from anybody_studio.policy.rotations import quat_from_axis_angle, quat_to_rot6d, to_anchor_frame
from anybody_studio.robot import facts as F
from anybody_studio.sim.state import RobotState
from trainer.config import EnvConfig, RewardConfig, check_reward_term
from trainer.domain_rand import DomainRandomizer, make_backend
from trainer.rewards import kernel, penalty_costs
from trainer.stage3_policy import pack_policy_obs
from trainer.terminations import projected_gravity

ANCHOR_ID = F.body_index(F.ANCHOR_BODY)
KP5_IDS = list(F.KP5_BODY_IDS)
SHARED_PENALTIES = ("undesired_contacts", "action_rate", "joint_limit", "joint_acc", "joint_torque")


class Task(abc.ABC):
    """What a stage-3 task defines. All tensors are batched over the env's N envs."""

    name: str
    mask_mode: str
    """The pinned keypoint mask (paper table C.1)."""
    episode_length_s: float = 10.0
    random_heading: bool = True
    """Start each episode facing a random direction (else +x, e.g. for world-axis-aligned obstacles)."""

    def setup(self, num_envs: int, device, generator: torch.Generator) -> None:
        self.n, self.device, self.g = num_envs, torch.device(device), generator
        self.t = torch.zeros(num_envs, device=self.device)
        self.visible = torch.tensor(FIXED_MASK_MODES[self.mask_mode], device=self.device)
        """(5,) the pinned mask's visible keypoints."""

    @abc.abstractmethod
    def reset(self, ids: torch.Tensor, state: RobotState) -> None:
        """New commands for ``ids`` given their initial state (time restarts at 0)."""

    @abc.abstractmethod
    def targets(self, times: torch.Tensor) -> torch.Tensor:
        """(N, 5, T, 3) world targets of the KP5 keypoints at per-env ``times`` (N, T) (NaN where unused)."""

    def advance(self, dt: float) -> None:
        self.t += dt

    @abc.abstractmethod
    def rewards(self, state: RobotState) -> dict[str, torch.Tensor]:
        """Weighted task reward terms (N,) at the current time (before the control-dt scale)."""

    def terminations(self, state: RobotState) -> dict[str, torch.Tensor]:
        """Task-specific failure terminations (bool (N,))."""
        return {}

    def successes(self, state: RobotState) -> torch.Tensor:
        """Episodes that ended in success this tick (bootstrapped like time-outs)."""
        return torch.zeros(self.n, dtype=torch.bool, device=self.device)

    def run_to_time_limit(self) -> None:
        """Turn off an early training success, so that episodes run to their time limit, where table 2 scores
        them (reach). A task whose episode ends at its own completion (writing: the word is done) keeps it."""
        return None

    def boxes(self) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
        """Obstacle boxes (centres (N,5,3) world, half-extents (N,5,3), valid (N,5)) or None."""
        return None

    def _visible_mean(self, err: torch.Tensor) -> torch.Tensor:
        """(N,) the mean over the pinned mask's visible keypoints of a per-keypoint error (N, 5)."""
        return err[:, self.visible].mean(-1)

    def poi_error(self, state: RobotState) -> torch.Tensor:
        """(N,) world-frame position error of the visible keypoints now (m), averaged over them."""
        target = self.targets(self.t[:, None])[:, :, 0]
        return self._visible_mean((state.body_pos_w[:, KP5_IDS] - target).norm(dim=-1))

    def poi_vel_error(self, state: RobotState, dt: float) -> torch.Tensor:
        """(N,) world-frame velocity error of the visible keypoints now (m/s), averaged over them: each body's
        linear velocity against its target's forward difference over ``dt``, as the tasks' velocity terms."""
        target = self.targets(self.t[:, None] + torch.tensor([0.0, dt], device=self.device))
        vel = (target[:, :, 1] - target[:, :, 0]) / dt
        return self._visible_mean((state.body_lin_vel_w[:, KP5_IDS] - vel).norm(dim=-1))

    def metrics(self) -> dict[str, float]:
        return {}


class KeypointTaskEnv(VecEnv):
    """Vectorised stage-3 env (rsl_rl ``VecEnv``) around a :class:`Task` and the frozen decoder."""

    def __init__(
        self,
        cfg: EnvConfig,
        task: Task,
        decoder: torch.nn.Module,
        seed: int = 0,
        device: str = "cpu",
        stagger_first_episodes: bool = False,
        poi_precision: tuple[float, float] = (0.0, 0.05),
        poi_vel_precision: tuple[float, float] = (0.0, 0.2),
        poi_tail: tuple[float, float] = (0.0, 0.04),
        poi_limit: float = 0.0,
    ):
        """``stagger_first_episodes``: the first episodes time out (bootstrapped) after a random share of the
        limit, so the envs do not stay in lock-step (for training; evaluation runs every episode in full).
        ``poi_precision``: (weight, sigma) of the extra fine POI kernel ``poi_precise`` (weight 0: none);
        ``poi_vel_precision``: the same on the POI velocity error, ``poi_vel_precise``;
        ``poi_tail``: (weight, threshold) of the penalty ``poi_tail`` = -weight * max(0, POI error - threshold);
        ``poi_limit``: a failure termination ``poi_limit`` (not bootstrapped) once the POI error exceeds it (m; 0: off)."""
        if not poi_limit >= 0:
            raise ValueError(f"poi_limit is a distance in m, at least 0 (0 is off), got {poi_limit}")
        self.poi_limit = float(poi_limit)
        self.poi_precision = check_reward_term("poi_precision", poi_precision)
        self.poi_vel_precision = check_reward_term("poi_vel_precision", poi_vel_precision)
        self.poi_tail = check_reward_term("poi_tail", poi_tail, "threshold")
        self.cfg, self.task, self.decoder = cfg, task, decoder
        self.num_envs = cfg.num_envs
        self.num_actions = decoder.net[0].in_features - L.PROPRIO_DIM
        self.device = torch.device(device)
        self.dt = F.CONTROL_DT
        self.max_episode_length = int(round(task.episode_length_s / self.dt))
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.backend = make_backend(cfg, seed, device)
        self.randomizer = DomainRandomizer(cfg.domain_rand, self.backend, self.generator, self.dt)
        n = self.num_envs
        self.builder = ObservationBuilder(n, device=self.device)
        self.default_joint_pos = self.randomizer.default_joint_pos(n).to(self.device)
        self.builder.set_default_joint_pos(self.default_joint_pos)
        self.action_scale = torch.as_tensor(F.ACTION_SCALE, dtype=torch.float32, device=self.device)
        self._offsets = torch.as_tensor(L.kp_offsets_s(), dtype=torch.float32, device=self.device)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self.last_action = torch.zeros(n, F.NUM_JOINTS, device=self.device)
        self.episode_return = torch.zeros(n, device=self.device)
        self.rewards_cfg = RewardConfig()
        self._start_offset = torch.zeros(n, dtype=torch.long, device=self.device)
        """Where each env's episode clock started (non-zero only for staggered first episodes)."""
        task.setup(n, self.device, self.generator)
        self.kp_visible = task.visible.expand(n, 5).clone()
        self._reset_envs(torch.arange(n, device=self.device))
        if stagger_first_episodes:
            self.episode_length_buf = torch.randint(
                self.max_episode_length, (n,), generator=self.generator, device=self.device
            )
            self._start_offset = self.episode_length_buf.clone()
        self.state = self.backend.state()
        self._observe()

    # -- observations ---------------------------------------------------------------------------
    def _observe(self) -> None:
        times = self.task.t[:, None] + self._offsets[None]
        window = KeypointWindow(self.task.targets(times), self.kp_visible)
        self.obs = self.builder.update(self.state, self.last_action, keypoints=window)
        boxes = self.task.boxes()
        if boxes is None:
            self.box_tok = torch.zeros(self.num_envs, L.NUM_BOXES, L.BOX_DIM, device=self.device)
        else:
            self.box_tok = box_tokens(self.state, *boxes)
        self._window_w = window.positions_w

    def get_observations(self) -> TensorDict:
        s = self.state
        policy = pack_policy_obs(self.obs.kp_tokens, self.obs.kp_visible, self.obs.proprio, self.box_tok)
        a_pos, a_quat = s.body_pos_w[:, ANCHOR_ID], s.body_quat_w[:, ANCHOR_ID]
        ref_local = to_anchor_frame(a_pos, a_quat, self._window_w.reshape(self.num_envs, -1, 3))
        ref_local = torch.nan_to_num(ref_local.reshape(self.num_envs, -1), nan=0.0)
        torso = torch.cat(
            [a_pos, quat_to_rot6d(a_quat), s.body_lin_vel_w[:, ANCHOR_ID], s.body_ang_vel_w[:, ANCHOR_ID]], -1
        )
        phase = (self.episode_length_buf.float() / self.max_episode_length)[:, None]
        critic = torch.cat([self.obs.proprio, torso, ref_local, self.box_tok.reshape(self.num_envs, -1), phase], -1)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs], device=self.device)

    # -- stepping -------------------------------------------------------------------------------
    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Raw (default-relative) joint actions of latents ``z`` under the current proprioception."""
        with torch.no_grad():
            return self.decoder(unit(z), self.obs.proprio)

    def step(self, z: torch.Tensor):
        action = self.decode(z.to(self.device))
        self.backend.set_targets(self.default_joint_pos + self.action_scale * action)
        self.backend.step(F.CONTROL_DECIMATION)
        state = self.backend.state()
        self.task.advance(self.dt)
        self.episode_length_buf += 1
        terms = self.task.rewards(state)
        poi_err = self.task.poi_error(state)
        weight, sigma = self.poi_precision
        if weight > 0:
            terms["poi_precise"] = weight * kernel(poi_err.square(), sigma)
        weight, sigma = self.poi_vel_precision
        if weight > 0:
            terms["poi_vel_precise"] = weight * kernel(self.task.poi_vel_error(state, self.dt).square(), sigma)
        weight, threshold = self.poi_tail
        if weight > 0:
            terms["poi_tail"] = -weight * (poi_err - threshold).clamp_min(0.0)
        costs = penalty_costs(
            self.backend.contact_forces().float(), action, self.last_action, state.joint_pos,
            self.backend.joint_acc().float(), self.backend.joint_torques().float(), self.rewards_cfg.soft_limit_factor,
        )  # fmt: skip
        for k in SHARED_PENALTIES:
            terms[k] = getattr(self.rewards_cfg, k) * costs[k]
        reward = self.dt * torch.stack(list(terms.values())).sum(0)
        reward = torch.where(torch.isfinite(reward), reward, torch.zeros_like(reward))
        fails = {"fall": self._fallen(state), **self.task.terminations(state)}
        if self.poi_limit > 0:
            fails["poi_limit"] = poi_err > self.poi_limit
        terminated = torch.stack(list(fails.values())).any(0)
        success = self.task.successes(state) & ~terminated
        time_out = ((self.episode_length_buf >= self.max_episode_length) | success) & ~terminated
        done = terminated | time_out
        self.episode_return += reward
        done_ids = done.nonzero().squeeze(-1)
        extras = {
            "time_outs": time_out,
            "log": {f"reward/{k}": v.mean() for k, v in terms.items()},
            "termination": fails,
            "tracking_error": {"poi_pos": poi_err},
            "episodes": {
                "return": self.episode_return[done_ids].clone(),
                "length": (self.episode_length_buf - self._start_offset)[done_ids],
                "failed": terminated[done_ids].clone(),
                "success": success[done_ids].clone(),
            },
        }
        self.randomizer.maybe_push(self.num_envs)
        self.last_action = action.clone()
        self.state = state
        if len(done_ids):
            self._reset_envs(done_ids)
            self.state = self.backend.state()
        self._observe()
        return self.get_observations(), reward, done.long(), extras

    def _fallen(self, state: RobotState) -> torch.Tensor:
        torso_z = state.body_pos_w[:, ANCHOR_ID, 2]
        tilt = projected_gravity(state.body_quat_w[:, ANCHOR_ID])[:, 2] > -0.5  # more than 60 degrees
        return (torso_z < 0.6) | tilt | ~torch.isfinite(state.body_pos_w).all(-1).all(-1)

    def _reset_envs(self, ids: torch.Tensor) -> None:
        """Standing start at the origin: home pose, random heading, small joint noise."""
        m = len(ids)
        qpos = torch.as_tensor(F.home_qpos(), dtype=torch.float32, device=self.device).repeat(m, 1)
        yaw = (torch.rand(m, generator=self.generator, device=self.device) * 2 - 1) * math.pi
        yaw = yaw if self.task.random_heading else torch.zeros_like(yaw)
        axis = torch.tensor([0.0, 0.0, 1.0], device=self.device).expand(m, 3)
        qpos[:, 3:7] = quat_from_axis_angle(axis, yaw)
        qpos[:, 2] += self.randomizer.terrain_lift(ids)
        noise = (torch.rand(m, F.NUM_JOINTS, generator=self.generator, device=self.device) * 2 - 1) * 0.05
        qpos[:, 7:] += noise
        self.backend.reset(ids, qpos.double(), torch.zeros(m, 35, dtype=torch.float64))
        self.builder.reset(ids)
        self.last_action[ids] = (qpos[:, 7:] - self.default_joint_pos[ids]) / self.action_scale
        self.episode_length_buf[ids] = 0
        self._start_offset[ids] = 0
        self.episode_return[ids] = 0.0
        self.randomizer.reset_push_timers(ids)
        self.task.t[ids] = 0.0
        self.task.reset(ids, self.backend.state().index(ids))

    def restart(self) -> TensorDict:
        """Reset every env (fresh starts and task commands from the env's generator); return the observations.

        For evaluation: change the task's settings (e.g. a reach scene family) and start every episode anew.
        """
        self._reset_envs(torch.arange(self.num_envs, device=self.device))
        self.state = self.backend.state()
        self._observe()
        return self.get_observations()

    def close(self) -> None:
        close = getattr(self.backend, "close", None)
        if close is not None:
            close()
