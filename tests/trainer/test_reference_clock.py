import dataclasses

import numpy as np
import pytest
import torch

from anybody_studio.motion.clip import MotionClip
from anybody_studio.robot import facts as F
from trainer.config import train_config
from trainer.motion_library import MotionLibrary
from trainer.reference_clock import ReferenceClock
from trainer.tracking_env import TrackingEnv

from .conftest import standing_clip, swaying_clip


def _clock(holdable, fraction=1.0):
    return ReferenceClock(2, torch.as_tensor(holdable), 0.02, torch.Generator().manual_seed(0), fraction)


def test_a_hold_stops_the_clip_and_then_lets_it_go_on():
    clock = _clock([True] * 100)
    clock.reset(torch.tensor([0, 1]), torch.tensor([10, 20]), draw_holds=True)
    clock.t0[:], clock.length[:] = torch.tensor([3, 3]), torch.tensor([4, 0])
    ticks = torch.arange(10)[None].expand(2, -1)
    frames = clock.frame_at(ticks)
    assert frames[0].tolist() == [10, 11, 12, 13, 13, 13, 13, 13, 14, 15]
    assert frames[1].tolist() == list(range(20, 30))  # no hold: start + tick
    held = [clock.holding(torch.full((2,), t)).tolist() for t in range(9)]
    assert [h[0] for h in held] == [False] * 3 + [True] * 4 + [False] * 2
    assert not any(h[1] for h in held)


def test_a_hold_due_on_a_moving_frame_waits_for_a_still_one():
    holdable = [True] * 100
    holdable[12:15] = [False] * 3  # frames 12-14 move
    clock = _clock(holdable)
    clock.reset(torch.tensor([0, 1]), torch.tensor([10, 10]), draw_holds=True)
    clock.t0[:], clock.length[:] = 2, 5
    frames = [clock.enter(torch.full((2,), t), lambda f: f)[0].item() for t in range(1, 12)]
    assert clock.t0.tolist() == [5, 5]  # put off from frame 12 to frame 15, the first still one
    assert frames == [11, 12, 13, 14, 15, 15, 15, 15, 15, 15, 16]


def test_no_holds_draw_no_random_numbers():
    g = torch.Generator().manual_seed(3)
    before = g.get_state()
    clock = ReferenceClock(4, torch.ones(10, dtype=torch.bool), 0.02, g, fraction=0.0)
    clock.reset(torch.arange(4), torch.zeros(4, dtype=torch.long), draw_holds=True)
    assert torch.equal(g.get_state(), before)
    assert clock.length.eq(0).all()


def test_bad_hold_settings_are_refused():
    with pytest.raises(ValueError, match="fraction"):
        _clock([True], fraction=1.5)
    with pytest.raises(ValueError, match="duration range"):
        ReferenceClock(1, torch.ones(1, dtype=torch.bool), 0.02, torch.Generator(), 0.5, duration_s=(3.0, 1.0))


def _walking_clip(seconds=3.0) -> MotionClip:
    """The home pose translated forward at 0.5 m/s: the pelvis never still."""
    t = int(seconds * 50)
    root = np.tile(F.HOME_ROOT_POS, (t, 1))
    root[:, 0] += 0.5 * np.arange(t) / 50
    return MotionClip(fps=50, root_pos=root, root_quat=np.tile([1.0, 0, 0, 0], (t, 1)),
                      joint_pos=np.tile(F.HOME_JOINT_POS, (t, 1)), name="glide")  # fmt: skip


def test_quasi_static_rows_tell_still_frames_from_moving_ones():
    lib = MotionLibrary([standing_clip(2.0), _walking_clip(2.0)])
    still = lib.quasi_static_rows(0.1)
    assert still[:100].all() and not still[100:].any()


def test_a_held_reference_stands_still_in_the_env():
    cfg = train_config("tiny")
    rand = dataclasses.replace(cfg.env.domain_rand, enabled=False)
    env_cfg = dataclasses.replace(cfg.env, num_envs=2, hold_fraction=1.0, domain_rand=rand)
    env = TrackingEnv(env_cfg, MotionLibrary([swaying_clip(8.0)]), seed=0)
    env.restart(torch.zeros(2, dtype=torch.long), torch.zeros(2, dtype=torch.long))
    assert env.clock.length.eq(0).all()  # evaluation starts never hold
    env._reset_envs(torch.arange(2), None, None)  # sampled starts draw holds (fraction 1: every episode)
    env.clock.t0[:], env.clock.length[:] = 5, 20
    start = env.frame.clone()
    seen = []
    for _ in range(30):
        env.step(torch.zeros(2, F.NUM_JOINTS))
        if env.episode_length_buf.eq(0).any():
            pytest.fail("the episode ended during the test")
        seen.append((env.frame.clone(), env.reference(), env.keypoint_window()))
    frames = torch.stack([f for f, _, _ in seen])  # frames[k]: at episode tick k + 1
    assert (frames[:4] == start + torch.arange(1, 5)[:, None]).all()
    assert (frames[4:25] == start + 5).all()  # ticks 5-25: held
    assert (frames[25:] == start + torch.arange(6, 11)[:, None]).all()  # then the clip goes on
    _, ref, window = seen[10]  # tick 11: inside the hold
    assert ref.joint_vel.abs().max() == 0 and ref.body_lin_vel_w.abs().max() == 0
    future = window[:, :, -1]  # the window's last (furthest future) frame
    now = env.motions.body_pos_at_rows(env.motions.rows(env.clip, frames[10]), list(F.KP5_BODY_IDS))
    torch.testing.assert_close(future, now)  # the future stands still at the held frame
    _, moving, _ = seen[1]
    assert moving.joint_vel.abs().max() > 0  # before the hold the swaying arms move


def test_the_env_reference_follows_steps_restarts_and_resets():
    """The reference is looked up once per tick; it must still be the current tick's after every change."""
    cfg = train_config("tiny")
    rand = dataclasses.replace(cfg.env.domain_rand, enabled=False)
    env_cfg = dataclasses.replace(cfg.env, num_envs=2, domain_rand=rand)
    env = TrackingEnv(env_cfg, MotionLibrary([swaying_clip(4.0), standing_clip(4.0)]), seed=0)

    def assert_current():
        fresh = env.motions.frames(env.clip, env.frame)
        for field in dataclasses.fields(fresh):
            torch.testing.assert_close(getattr(env.reference(), field.name), getattr(fresh, field.name))

    env.restart(torch.tensor([0, 0]), torch.tensor([10, 40]))
    assert_current()
    for _ in range(3):
        env.step(torch.zeros(2, F.NUM_JOINTS))
        assert_current()
    env.restart(torch.tensor([1, 0]), torch.tensor([5, 150]))
    assert_current()
    env._reset_envs(torch.tensor([1]), torch.tensor([0]), torch.tensor([60]))
    assert_current()
    assert env.frame.tolist() == [5, 60]
