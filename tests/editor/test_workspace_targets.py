"""Target resolution (world-fixed vs carried), enabling, and workspace clamping."""

import math

import numpy as np
import pytest

from anybody_studio.editor.mask_modes import BERNOULLI, FIXED_MASK_MODES, MASK_MODES, mask_for_mode, mode_of_mask
from anybody_studio.editor.targets import KeypointTargets
from anybody_studio.editor.workspace import DEFAULT_WORKSPACE, RobotPose, yaw_of_quat
from anybody_studio.robot import facts as F


def pose(x=0.0, y=0.0, yaw=0.0, torso_z=0.83) -> RobotPose:
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    return RobotPose.from_arrays([x, y, 0.78], q, [x, y, torso_z])


HOME_KP = np.array([[0.0, 0.0, 0.83], [0.0, 0.22, 0.72], [0.0, -0.22, 0.72], [0.0, 0.12, 0.03], [0.0, -0.12, 0.03]])


def test_yaw_and_heading_frame_round_trip():
    p = pose(1.0, -2.0, yaw=0.7)
    assert yaw_of_quat([math.cos(0.35), 0, 0, math.sin(0.35)]) == pytest.approx(0.7)
    pts = np.array([[0.3, 0.1, 0.9], [-1.0, 2.0, 0.0]])
    np.testing.assert_allclose(p.world_to_heading(p.heading_to_world(pts)), pts, atol=1e-12)
    # x forward in the heading frame is along the yaw direction, from the pelvis' ground point.
    np.testing.assert_allclose(p.heading_to_world([1.0, 0, 0]), [1 + math.cos(0.7), -2 + math.sin(0.7), 0.0])


def test_targets_inside_workspace_are_untouched_and_far_ones_are_projected():
    p = pose()
    q, moved = DEFAULT_WORKSPACE.clamp("left_wrist", [0.1, 0.3, 0.9], p)
    assert moved == 0.0 and np.allclose(q, [0.1, 0.3, 0.9])
    q, moved = DEFAULT_WORKSPACE.clamp("left_wrist", [3.0, 0.1, 1.3], p)
    shoulder = np.array([0.0, 0.10, 0.83 + 0.25])
    assert moved > 2.0
    assert np.linalg.norm(q - shoulder) == pytest.approx(0.55)
    # The torso may lead the pelvis by 0.35 m horizontally (a pull to walk), never float too high.
    q, moved = DEFAULT_WORKSPACE.clamp("torso", [2.0, 0.0, 1.5], p)
    assert q == pytest.approx([0.35, 0.0, 1.0])
    # Ankles stay near the ground.
    q, _ = DEFAULT_WORKSPACE.clamp("left_ankle", [0.1, 0.12, 0.9], p)
    assert q[2] == pytest.approx(0.45)


def test_workspace_moves_with_the_robot():
    far = pose(5.0, 5.0, yaw=math.pi / 2)
    q, moved = DEFAULT_WORKSPACE.clamp("torso", [5.2, 5.0, 0.8], far)
    assert moved == 0.0
    q, moved = DEFAULT_WORKSPACE.clamp("torso", [0.0, 0.0, 0.8], far)
    assert moved > 6.0 and np.hypot(q[0] - 5.0, q[1] - 5.0) == pytest.approx(0.35)


def test_enabled_keypoint_starts_at_the_robot_and_disabled_is_nan():
    t = KeypointTargets()
    t.set_mask(FIXED_MASK_MODES["vr"])
    res = t.resolve(pose(), HOME_KP)
    assert res.enabled.tolist() == [True, True, True, False, False]
    np.testing.assert_allclose(res.commanded_w[:3], HOME_KP[:3])
    assert np.isnan(res.commanded_w[3:]).all() and (res.clamped_by == 0).all()


def test_world_fixed_target_stays_while_carried_target_follows():
    t = KeypointTargets()
    start = pose()
    t.place("right_wrist", [0.2, -0.3, 0.9], start)
    moved = pose(0.5, 0.0, yaw=0.0)
    i = F.KP5.index("right_wrist")
    assert t.resolve(moved, HOME_KP).requested_w[i] == pytest.approx([0.2, -0.3, 0.9])
    t.set_frame("robot", moved)  # switching keeps the target where it is now...
    assert t.resolve(moved, HOME_KP).requested_w[i] == pytest.approx([0.2, -0.3, 0.9])
    turned = pose(1.5, 0.0, yaw=math.pi)  # ...then it is carried: 0.3 m behind-left of the new heading
    np.testing.assert_allclose(t.resolve(turned, HOME_KP).requested_w[i], [1.5 + 0.3, 0.3, 0.9], atol=1e-9)


def test_dragging_the_torso_carries_the_wrists_the_user_has_not_placed():
    t = KeypointTargets()
    start = t.resolve(pose(), HOME_KP).requested_w.copy()  # every target adopted from the robot
    li, ri, la = (F.KP5.index(k) for k in ("left_wrist", "right_wrist", "left_ankle"))
    t.place("right_wrist", start[ri] + [0.1, 0.0, 0.1], pose())  # a placed hand stays pinned
    down = start[0] + [0.0, 0.0, -0.2]
    t.place("torso", start[0] + [0.0, 0.0, -0.1], pose())
    t.place("torso", down, pose())
    res = t.resolve(pose(), HOME_KP).requested_w
    np.testing.assert_allclose(res[0], down)
    np.testing.assert_allclose(res[li], start[li] + [0.0, 0.0, -0.2])  # carried by the whole drag
    np.testing.assert_allclose(res[ri], start[ri] + [0.1, 0.0, 0.1])
    np.testing.assert_allclose(res[la], start[la])  # the feet stay where they are
    assert not t.placed_by_user("left_wrist") and t.placed_by_user("right_wrist")
    t.clear()
    assert not t.placed_by_user("right_wrist")


def test_carried_wrists_move_in_the_robot_frame_too():
    t = KeypointTargets(frame="robot")
    turned = pose(1.0, 2.0, yaw=math.pi / 2)
    start = t.resolve(turned, HOME_KP).requested_w.copy()
    li = F.KP5.index("left_wrist")
    t.place("torso", start[0] + [0.05, 0.0, -0.1], turned)
    np.testing.assert_allclose(t.resolve(turned, HOME_KP).requested_w[li], start[li] + [0.05, 0.0, -0.1])


def test_clamped_request_is_reported_and_commanded_inside():
    t = KeypointTargets()
    res = t.resolve(pose(), HOME_KP)
    t.place("left_wrist", [0.0, 2.0, 0.9], pose())
    res = t.resolve(pose(), HOME_KP)
    i = F.KP5.index("left_wrist")
    assert res.requested_w[i] == pytest.approx([0.0, 2.0, 0.9])
    assert res.clamped_by[i] == pytest.approx(np.linalg.norm(res.requested_w[i] - res.commanded_w[i]))
    assert res.clamped_by[i] > 1.0


def test_disable_then_enable_forgets_the_old_target():
    t = KeypointTargets()
    t.place("torso", [0.2, 0.0, 0.7], pose())
    t.set_enabled("torso", False)
    t.set_enabled("torso", True)
    assert t.resolve(pose(), HOME_KP).commanded_w[0] == pytest.approx(HOME_KP[0])


def test_bad_inputs_are_refused():
    t = KeypointTargets()
    with pytest.raises(KeyError):
        t.set_enabled("nose", True)
    with pytest.raises(ValueError):
        t.place("torso", [np.nan, 0, 1], pose())
    with pytest.raises(ValueError):
        t.set_frame("moon", pose())
    with pytest.raises(ValueError):
        t.set_mask([True, False])


def test_eight_mask_modes():
    assert len(MASK_MODES) == 8 and MASK_MODES[-1] == BERNOULLI
    assert mask_for_mode("vr") == (True, True, True, False, False)
    assert mask_for_mode("both-ankles") == (False, False, False, True, True)
    assert mode_of_mask(mask_for_mode("left-wrist")) == "left-wrist"
    assert mode_of_mask((True, False, False, False, True)) is None
    rng = np.random.default_rng(0)
    draws = np.array([mask_for_mode(BERNOULLI, rng) for _ in range(2000)])
    assert draws.any(axis=1).all()  # never all masked
    # P(keep | not all masked) = 0.4 / (1 - 0.6**5)
    assert draws.mean() == pytest.approx(0.4 / (1 - 0.6**5), abs=0.02)
    with pytest.raises(KeyError):
        mask_for_mode("everything")
