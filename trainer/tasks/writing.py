"""In-air writing (paper C): the right wrist traces a random word on a vertical board in front of the robot.

The word's path (strokes plus pen-up moves, :mod:`trainer.tasks.strokes`) is placed at a random scale and
torso-relative position at the start of the episode, preceded by a lead-in from the wrist's start; the target
runs along it at a constant speed, then holds for a second. The episode ends (bootstrapped) when the path is
done, or fails once the wrist's running RMS error exceeds 0.5 m after a 1.2 s grace window (paper C.3).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from anybody_studio.policy.rotations import yaw_angle
from anybody_studio.robot import facts as F
from anybody_studio.sim.state import RobotState
from trainer.tasks.base import ANCHOR_ID, Task
from trainer.tasks.strokes import random_word, word_path
from trainer.terminations import projected_gravity

RIGHT_WRIST = F.body_index(F.KEYPOINT_BODIES["right_wrist"])
MAX_POINTS = 160


class WritingTask(Task):
    name = "writing"
    mask_mode = "right-wrist"
    episode_length_s = 14.0
    height_range = (0.08, 0.2)
    """Letter height (m)."""
    max_width = 0.35
    forward_range = (0.30, 0.45)
    """Board distance in front of the torso (m)."""
    far_board_share = 0.0
    """Share of words laid out on a board in the far third of ``forward_range`` (a training emphasis, set by
    :meth:`emphasise_far_boards`; 0 draws every distance uniformly, as table 2 does)."""
    left_edge_range = (-0.05, 0.10)
    """Lateral position of the word's left edge (m, + = robot's left)."""
    bottom_range = (0.05, 0.35)
    """Height of the word's baseline above the torso origin (m)."""
    speed_range = (0.15, 0.3)
    """Speed of the target along the path (m/s)."""
    hold_s = 1.0
    grace_steps = 60
    rms_limit = 0.5

    def setup(self, num_envs, device, generator):
        super().setup(num_envs, device, generator)
        self.rng = np.random.default_rng(int(torch.randint(2**31, (1,), generator=generator, device=self.device)))
        n = num_envs
        self.points = torch.zeros(n, MAX_POINTS, 3, device=self.device)
        self.arc = torch.zeros(n, MAX_POINTS, device=self.device)
        self.speed = torch.ones(n, device=self.device)
        self.duration = torch.ones(n, device=self.device)
        self.path_end = torch.zeros(n, device=self.device)
        self.sq_err = torch.zeros(n, device=self.device)
        self.steps = torch.zeros(n, device=self.device)
        self.max_err = torch.zeros(n, device=self.device)
        self.wrist_offset = torch.zeros(n, 3, device=self.device)
        """(N, 3) the wrist's offset from its target at the last step (world frame, m)."""
        self.board_distance = torch.zeros(n, device=self.device)
        """(N,) distance of each env's board in front of the torso when the word was laid out (m)."""
        self.board_yaw = np.zeros(n)
        """(N,) heading of the torso when the word was laid out: the board faces it (rad)."""
        self.words: list[str] = [""] * n

    def _sample_path(self, wrist: np.ndarray, torso: np.ndarray, yaw: float) -> tuple[str, np.ndarray, float]:
        """A random word, its path from ``wrist`` (world, m) and its board's distance in front of the torso (m)."""
        r = self.rng
        for _ in range(20):
            word = random_word(r)
            uv, _ = word_path(word, r.uniform(*self.height_range), self.max_width)
            if len(uv) + 1 <= MAX_POINTS:
                break
        near, far = self.forward_range
        if self.far_board_share and r.uniform() < self.far_board_share:  # no extra draw when off: same words
            near = self.board_thirds()[1]
        fwd, left = r.uniform(near, far), r.uniform(*self.left_edge_range)
        bottom = r.uniform(*self.bottom_range)
        local = np.stack([np.full(len(uv), fwd), left - uv[:, 0], bottom + uv[:, 1]], -1)
        c, s = math.cos(yaw), math.sin(yaw)
        world = np.stack(
            [torso[0] + c * local[:, 0] - s * local[:, 1], torso[1] + s * local[:, 0] + c * local[:, 1],
             torso[2] + local[:, 2]], -1,
        )  # fmt: skip
        return word, np.concatenate([wrist[None], world]), fwd

    @classmethod
    def board_thirds(cls) -> tuple[float, float]:
        """The board distances (m) that split ``forward_range`` into thirds: near, middle and far boards."""
        near, far = cls.forward_range
        return near + (far - near) / 3, near + 2 * (far - near) / 3

    def emphasise_far_boards(self, share: float) -> None:
        """Lay out ``share`` of the words on a board in the far third of the distance range, where the reach from
        the hanging wrist to the word's first point is longest (training only: evaluation keeps the uniform draw)."""
        if not 0.0 <= share <= 1.0:
            raise ValueError(f"far_board_share is a share of the words, in [0, 1], got {share}")
        self.far_board_share = float(share)

    def reset(self, ids, state: RobotState):
        wrist = state.body_pos_w[:, RIGHT_WRIST].cpu().numpy()
        torso = state.body_pos_w[:, ANCHOR_ID].cpu().numpy()
        yaw = yaw_angle(state.body_quat_w[:, ANCHOR_ID]).cpu().numpy()
        for k, i in enumerate(ids.tolist()):
            self.board_yaw[i] = yaw[k]
            word, path, self.board_distance[i] = self._sample_path(wrist[k], torso[k], float(yaw[k]))
            self.words[i] = word
            pts = torch.as_tensor(path, dtype=torch.float32, device=self.device)
            seg = (pts[1:] - pts[:-1]).norm(dim=-1)
            arc = torch.cat([torch.zeros(1, device=self.device), torch.cumsum(seg, 0)])
            m = len(pts)
            self.points[i, :m], self.points[i, m:] = pts, pts[-1]
            self.arc[i, :m], self.arc[i, m:] = arc, arc[-1] + torch.arange(1, MAX_POINTS - m + 1, device=self.device)
            self.path_end[i] = arc[-1]
            speed = float(self.rng.uniform(*self.speed_range))
            self.speed[i] = speed
            self.duration[i] = min(float(arc[-1]) / speed + self.hold_s, self.episode_length_s - 0.02)
        self.sq_err[ids] = 0.0
        self.steps[ids] = 0.0
        self.max_err[ids] = 0.0

    def wrist_target(self, times: torch.Tensor) -> torch.Tensor:
        """(N, T, 3) target positions along each env's path at ``times`` (N, T)."""
        s = torch.minimum(times.clamp_min(0) * self.speed[:, None], self.path_end[:, None])
        hi = torch.searchsorted(self.arc.contiguous(), s.contiguous()).clamp(1, MAX_POINTS - 1)
        lo = hi - 1
        a0, a1 = self.arc.gather(1, lo), self.arc.gather(1, hi)
        w = ((s - a0) / (a1 - a0).clamp_min(1e-9)).clamp(0, 1)[..., None]
        p0 = self.points.gather(1, lo[..., None].expand(lo.shape + (3,)))
        p1 = self.points.gather(1, hi[..., None].expand(hi.shape + (3,)))
        return p0 + w * (p1 - p0)

    def lead_in_s(self) -> torch.Tensor:
        """(N,) when each env's target reaches its word's first point (s after the episode's start)."""
        return (self.points[:, 1] - self.points[:, 0]).norm(dim=-1) / self.speed

    def lead_in_ticks(self, dt: float) -> torch.Tensor:
        """(N,) ticks of each env's lead-in: ticks k = 0, 1, ... lie at (k + 1) dt, those up to the word's start."""
        return torch.floor(self.lead_in_s() / dt + 1e-6).long()

    def targets(self, times):
        out = torch.full((self.n, 5) + times.shape[1:] + (3,), math.nan, device=self.device)
        out[:, 2] = self.wrist_target(times)
        return out

    def rewards(self, state: RobotState):
        now = self.t[:, None]
        target = self.wrist_target(now)[:, 0]
        vel = (self.wrist_target(now + 0.02)[:, 0] - target) / 0.02
        self.wrist_offset = state.body_pos_w[:, RIGHT_WRIST] - target
        err = self.wrist_offset.norm(dim=-1)
        self.sq_err += err.square()
        self.steps += 1
        writing = self.t > self.lead_in_s()
        self.max_err = torch.where(writing, torch.maximum(self.max_err, err), self.max_err)
        tilt = projected_gravity(state.body_quat_w[:, ANCHOR_ID])[:, :2].square().sum(-1)
        return {
            "poi_pos": 12.0 * torch.exp(-err.square() / 0.3**2),
            "poi_lin_vel": 6.0 * torch.exp(-(state.body_lin_vel_w[:, RIGHT_WRIST] - vel).square().sum(-1) / 1.0),
            "upright": -1.0 * tilt,
        }

    def terminations(self, state: RobotState):
        rms = (self.sq_err / self.steps.clamp_min(1)).sqrt()
        return {"writing_rms": (self.steps > self.grace_steps) & (rms > self.rms_limit)}

    def successes(self, state: RobotState):
        """The word is done (the episode ends and bootstraps); table 2 judges it by ``max_err``."""
        return self.t >= self.duration
