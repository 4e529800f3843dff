import math

import pytest
import torch

from anybody_studio.robot import facts as F
from trainer.config import RewardConfig
from trainer.motion_library import MotionLibrary
from trainer.rewards import (
    ALLOWED_CONTACT_IDS,
    ANCHOR_ID,
    TRACK_IDS,
    Pose,
    extension_points,
    penalty_costs,
    total_reward,
    tracking_errors,
)

from .conftest import standing_clip


@pytest.fixture(scope="module")
def ref() -> Pose:
    f = MotionLibrary([standing_clip(1.0)]).frames(torch.tensor([0]), torch.tensor([10]))
    return Pose(f.body_pos_w, f.body_quat_w, f.body_lin_vel_w, f.body_ang_vel_w)


def _copy(p: Pose) -> Pose:
    return Pose(*(t.clone() for t in (p.body_pos_w, p.body_quat_w, p.body_lin_vel_w, p.body_ang_vel_w)))


def _yaw(angle: float) -> torch.Tensor:
    return torch.tensor([math.cos(angle / 2), 0, 0, math.sin(angle / 2)])


def test_perfect_tracking_has_zero_error(ref):
    errs = tracking_errors(_copy(ref), ref)
    for name, e in errs.items():
        assert e.item() == pytest.approx(0.0, abs=1e-10), name


def test_shifting_the_whole_robot_is_an_anchor_error_only(ref):
    robot = _copy(ref)
    robot.body_pos_w[..., 0] += 0.1  # 10 cm forward
    errs = tracking_errors(robot, ref)
    assert errs["anchor_pos"].item() == pytest.approx(0.01, rel=1e-5)
    assert errs["body_pos"].item() == pytest.approx(0.0, abs=1e-10)  # relative to the anchor
    assert errs["ext_pos"].item() == pytest.approx(0.01, rel=1e-5)  # world frame
    assert errs["feet_pos"].item() == pytest.approx(0.01, rel=1e-5)
    r, terms = total_reward(RewardConfig(), errs, _zero_costs(), dt=0.02)
    assert terms["anchor_pos"].item() == pytest.approx(0.02 * 2.0 * math.exp(-0.01 / 0.3**2), rel=1e-5)
    assert terms["ext_pos"].item() == pytest.approx(0.02 * 1.0 * math.exp(-0.01 / 0.5**2), rel=1e-5)


def test_one_body_offset_averages_over_the_fourteen(ref):
    robot = _copy(ref)
    wrist = F.body_index("left_wrist_yaw_link")
    robot.body_pos_w[0, wrist, 2] += 0.14
    errs = tracking_errors(robot, ref)
    assert errs["body_pos"].item() == pytest.approx(0.14**2 / 14, rel=1e-4)
    assert errs["vr3_pos"].item() == pytest.approx(0.14**2 / 3, rel=1e-4)
    assert errs["anchor_pos"].item() == 0


def test_joint_term_averages_the_squared_joint_errors_and_is_off_in_the_presets(ref):
    from trainer.config import train_config

    joints = torch.zeros(1, F.NUM_JOINTS)
    robot = Pose(*(t.clone() for t in (ref.body_pos_w, ref.body_quat_w, ref.body_lin_vel_w, ref.body_ang_vel_w)))
    robot.joint_pos = joints.clone()
    robot.joint_pos[0, F.JOINT_NAMES.index("left_hip_yaw_joint")] = 0.58  # twisted about a straight leg
    target = Pose(ref.body_pos_w, ref.body_quat_w, ref.body_lin_vel_w, ref.body_ang_vel_w, joints)
    errs = tracking_errors(robot, target)
    assert errs["joint_pos"].item() == pytest.approx(0.58**2 / F.NUM_JOINTS, rel=1e-5)
    assert "joint_pos" not in tracking_errors(_copy(ref), ref)  # poses without joints: no joint term
    costs = _zero_costs()
    for preset in ("paper", "cpu"):
        assert total_reward(train_config(preset).env.rewards, errs, costs, dt=0.02)[1]["joint_pos"].item() == 0.0
    w, sigma = 1.0, 0.3
    _, on = total_reward(RewardConfig(joint_pos=(w, sigma)), errs, costs, dt=0.02)
    assert on["joint_pos"].item() == pytest.approx(0.02 * w * math.exp(-(0.58**2 / F.NUM_JOINTS) / sigma**2))


def test_orientation_error_is_the_rotation_angle(ref):
    robot = _copy(ref)
    q = _yaw(0.3)
    robot.body_quat_w[0, ANCHOR_ID] = q
    errs = tracking_errors(robot, ref)
    assert errs["anchor_ori"].item() == pytest.approx(0.09, rel=1e-4)
    _, terms = total_reward(RewardConfig(scale_by_dt=False), errs, _zero_costs(), dt=0.02)
    assert terms["anchor_ori"].item() == pytest.approx(math.exp(-0.09 / 0.4**2), rel=1e-4)


def test_heading_of_reference_is_aligned_for_body_terms(ref):
    """A robot turned about z (whole body) has no relative body error but an anchor orientation error."""
    robot = _copy(ref)
    q = _yaw(0.5)
    from anybody_studio.policy.rotations import quat_apply, quat_mul

    anchor = robot.body_pos_w[0, ANCHOR_ID].clone()
    robot.body_pos_w[0] = anchor + quat_apply(q.expand(30, 4), robot.body_pos_w[0] - anchor)
    robot.body_quat_w[0] = quat_mul(q.expand(30, 4), robot.body_quat_w[0])
    errs = tracking_errors(robot, ref)
    assert errs["body_pos"].item() == pytest.approx(0.0, abs=1e-9)
    assert errs["body_ori"].item() == pytest.approx(0.0, abs=1e-9)
    assert errs["anchor_ori"].item() == pytest.approx(0.25, rel=1e-4)


def test_velocity_errors(ref):
    robot = _copy(ref)
    robot.body_lin_vel_w[..., 1] += 0.5
    robot.body_ang_vel_w[..., 2] += 1.0
    errs = tracking_errors(robot, ref)
    assert errs["anchor_lin_vel"].item() == pytest.approx(0.25, rel=1e-5)
    assert errs["body_lin_vel"].item() == pytest.approx(0.25, rel=1e-5)
    assert errs["body_ang_vel"].item() == pytest.approx(1.0, rel=1e-5)
    # a spinning body moves its offset points: v + w x r
    assert errs["ext_lin_vel"].item() > 0.25


def test_extension_points_sit_on_their_bodies(ref):
    pts = extension_points(ref)
    assert pts.shape == (1, 5, 3)
    head, lfoot = pts[0, 0], pts[0, 3]
    assert head[2] > ref.body_pos_w[0, ANCHOR_ID, 2] + 0.4
    assert abs(lfoot[2]) < 0.03  # the sole is at the floor in the home pose


def _zero_costs():
    z = torch.zeros(1)
    return {k: z for k in ("undesired_contacts", "action_rate", "joint_limit", "joint_acc", "joint_torque")}


def test_penalties_hand_computed():
    forces = torch.zeros(1, 30, 3)
    forces[0, F.body_index("left_knee_link"), 2] = 5.0  # knee on the floor: undesired
    forces[0, F.body_index("torso_link"), 0] = 0.5  # below 1 N: ignored
    forces[0, ALLOWED_CONTACT_IDS[0], 2] = 300.0  # a foot: allowed
    action = torch.zeros(1, 29)
    last = torch.zeros(1, 29)
    action[0, 3] = 0.5
    q = torch.as_tensor(F.HOME_JOINT_POS, dtype=torch.float32)[None].clone()
    knee = F.JOINT_NAMES.index("left_knee_joint")
    lo, hi = F.JOINT_LOWER[knee], F.JOINT_UPPER[knee]
    soft_hi = (lo + hi) / 2 + (hi - lo) / 2 * 0.9
    q[0, knee] = soft_hi + 0.1
    acc = torch.full((1, 29), 2.0)
    tau = torch.full((1, 29), 3.0)
    costs = penalty_costs(forces, action, last, q, acc, tau, 0.9)
    assert costs["undesired_contacts"].item() == 1
    assert costs["action_rate"].item() == pytest.approx(0.25)
    assert costs["joint_limit"].item() == pytest.approx(0.1, abs=1e-5)
    assert costs["joint_acc"].item() == pytest.approx(29 * 4.0)
    assert costs["joint_torque"].item() == pytest.approx(29 * 9.0)
    cfg = RewardConfig(scale_by_dt=False)
    errs = {k: torch.full((1,), 1e9) for k in TRACK_TERMS}
    r, terms = total_reward(cfg, errs, costs, dt=0.02)
    expected = -0.05 * 1 - 0.1 * 0.25 - 10.0 * 0.1 - 2.5e-7 * 116 - 1e-5 * 261
    assert r.item() == pytest.approx(expected, rel=1e-4)
    assert len(TRACK_IDS) == 14


TRACK_TERMS = (
    "anchor_pos anchor_ori anchor_lin_vel body_pos body_ori body_lin_vel body_ang_vel ext_pos vr3_pos feet_pos "
    "ext_ori ext_ang_vel ext_lin_vel"
).split()
