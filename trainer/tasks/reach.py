"""Obstacle reach (paper C): the right wrist goes to a world target among up to five axis-aligned boxes.

Scene families: ``open`` (no boxes), ``barrier`` (a wall to reach over), ``low-clearance`` (a shelf to reach
under), ``container`` (the target inside an open-top box). Rewards: fine and coarse POI position kernels and
a keep-out penalty on the penetration depth of the arm's points into the boxes. Training success: the wrist
within 8 cm of the target for 100 consecutive steps (the episode then ends, bootstrapped), unless
``run_to_time_limit`` turned it off (table 2's evaluation; ``anybody-train stage3 --no-end-on-success``).
"""

from __future__ import annotations

import math

import torch

from anybody_studio.robot import facts as F
from anybody_studio.sim.state import RobotState
from trainer.tasks.base import ANCHOR_ID, Task

RIGHT_WRIST = F.body_index(F.KEYPOINT_BODIES["right_wrist"])
FAMILIES = ("open", "barrier", "low-clearance", "container")
#: Robot points kept out of the boxes: right wrist, elbow, shoulder, hand tip region (body origins), radius.
KEEPOUT_BODIES = [F.body_index(b) for b in ("right_wrist_yaw_link", "right_elbow_link", "right_wrist_roll_link")]
KEEPOUT_RADIUS = 0.04
NUM_BOXES = 5


def box_penetration(points: torch.Tensor, centers: torch.Tensor, half: torch.Tensor, valid: torch.Tensor, radius=0.0):
    """Penetration depth (N, P, B) of spheres at ``points`` (N, P, 3) into boxes (N, B, 3)/(N, B, 3)/(N, B):
    the smallest push along an axis that separates them (0 when apart or the box is invalid)."""
    d = (half[:, None] + radius) - (points[:, :, None] - centers[:, None]).abs()
    depth = d.min(-1).values.clamp_min(0)
    return depth * valid[:, None].to(depth.dtype)


class ReachTask(Task):
    name = "reach"
    mask_mode = "right-wrist"
    episode_length_s = 8.0
    random_heading = False
    success_radius = 0.08
    success_steps = 100

    def setup(self, num_envs, device, generator, families: tuple[str, ...] = FAMILIES):
        super().setup(num_envs, device, generator)
        n = num_envs
        self.families = families
        self.family = torch.zeros(n, dtype=torch.long, device=self.device)
        self.target = torch.zeros(n, 3, device=self.device)
        self.centers = torch.zeros(n, NUM_BOXES, 3, device=self.device)
        self.half = torch.zeros(n, NUM_BOXES, 3, device=self.device)
        self.valid = torch.zeros(n, NUM_BOXES, dtype=torch.bool, device=self.device)
        self.close_steps = torch.zeros(n, device=self.device)

    def _u(self, m, lo, hi):
        return lo + (hi - lo) * torch.rand(m, generator=self.g, device=self.device)

    def reset(self, ids, state: RobotState):
        m = len(ids)
        torso = state.body_pos_w[:, ANCHOR_ID]
        fam = torch.randint(len(self.families), (m,), generator=self.g, device=self.device)
        target = torch.stack(
            [torso[:, 0] + self._u(m, 0.25, 0.5), torso[:, 1] + self._u(m, -0.45, 0.05), self._u(m, 0.7, 1.25)], -1
        )
        c = torch.zeros(m, NUM_BOXES, 3, device=self.device)
        h = torch.zeros(m, NUM_BOXES, 3, device=self.device)
        v = torch.zeros(m, NUM_BOXES, dtype=torch.bool, device=self.device)
        names = [self.families[i] for i in fam.tolist()]
        for k, name in enumerate(names):
            self._layout(name, target[k], torso[k], c[k], h[k], v[k])
        self.family[ids], self.target[ids] = fam, target
        self.centers[ids], self.half[ids], self.valid[ids] = c, h, v
        self.close_steps[ids] = 0

    def _layout(self, name, target, torso, c, h, v) -> None:
        """Boxes (centre, half-extents) of one scene, none of which contains the target."""
        u = float(torch.rand(1, generator=self.g, device=self.device))
        if name == "barrier":  # a wall between the robot and the target, lower than the target
            top = float(target[2]) - 0.12 - 0.1 * u
            x = (float(torso[0]) + 0.12 + float(target[0])) / 2
            c[0] = torch.tensor([x, float(target[1]), top / 2])
            h[0] = torch.tensor([0.02, 0.25, top / 2])
            v[0] = True
        elif name == "low-clearance":  # a shelf just above the path to the target
            bottom = float(target[2]) + 0.1 + 0.08 * u
            x0, x1 = float(torso[0]) + 0.15, float(target[0]) + 0.15
            c[0] = torch.tensor([(x0 + x1) / 2, float(target[1]), bottom + 0.02])
            h[0] = torch.tensor([(x1 - x0) / 2, 0.25, 0.02])
            v[0] = True
        elif name == "container":  # an open-top box around the target
            half_w, wall, depth = 0.12 + 0.05 * u, 0.01, 0.12
            floor = float(target[2]) - 0.08
            cx, cy = float(target[0]), float(target[1])
            zc = floor + depth / 2
            for i, (dx, dy, hx, hy) in enumerate(
                [
                    (half_w, 0, wall, half_w),
                    (-half_w, 0, wall, half_w),
                    (0, half_w, half_w, wall),
                    (0, -half_w, half_w, wall),
                ]
            ):
                c[i] = torch.tensor([cx + dx, cy + dy, zc])
                h[i] = torch.tensor([hx, hy, depth / 2])
                v[i] = True
            c[4] = torch.tensor([cx, cy, floor - wall])
            h[4] = torch.tensor([half_w, half_w, wall])
            v[4] = True

    def targets(self, times):
        out = torch.full((self.n, 5) + times.shape[1:] + (3,), float("nan"), device=self.device)
        out[:, 2] = self.target[:, None, :].expand(self.n, times.shape[1], 3)
        return out

    def boxes(self):
        return self.centers, self.half, self.valid

    def keepout_depth(self, state: RobotState) -> torch.Tensor:
        pts = state.body_pos_w[:, KEEPOUT_BODIES]
        return box_penetration(pts, self.centers, self.half, self.valid, KEEPOUT_RADIUS).sum((-1, -2))

    def rewards(self, state: RobotState):
        err_sq = (state.body_pos_w[:, RIGHT_WRIST] - self.target).square().sum(-1)
        close = err_sq.sqrt() < self.success_radius
        self.close_steps = torch.where(close, self.close_steps + 1, torch.zeros_like(self.close_steps))
        return {
            "poi_pos": 12.0 * torch.exp(-err_sq / 0.4**2),
            "poi_pos_coarse": 4.0 * torch.exp(-err_sq / 0.8**2),
            "keepout": -10.0 * self.keepout_depth(state),
        }

    def run_to_time_limit(self) -> None:
        self.success_steps = math.inf

    def successes(self, state: RobotState):
        return self.close_steps >= self.success_steps
