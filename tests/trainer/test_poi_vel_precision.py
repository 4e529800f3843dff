"""Stage 3's optional fine POI velocity kernel (``--poi-vel-precision WEIGHT SIGMA``): off by default."""

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from anybody_studio.robot import facts as F
from trainer.cli import Stage3Args
from trainer.config import train_config
from trainer.config_from_args import resolve_config
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv

WRIST = F.body_index(F.KEYPOINT_BODIES["right_wrist"])


def _env(task: str, poi_vel_precision=(0.0, 0.2)):
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    return KeypointTaskEnv(train_config("tiny").env, make_task(task), kp5.build("decoder"), seed=0,
                           poi_vel_precision=poi_vel_precision)  # fmt: skip


def _step(env):
    return env.step(torch.zeros(env.num_envs, env.num_actions))


def test_off_by_default():
    env = _env("reach")
    _, _, _, extras = _step(env)
    assert "reward/poi_vel_precise" not in extras["log"]
    env.close()


def test_a_still_target_scores_the_wrist_speed():
    weight, sigma = 3.0, 0.2
    env = _env("reach", (weight, sigma))
    _, _, _, extras = _step(env)
    speed = env.state.body_lin_vel_w[:, WRIST].norm(dim=-1)
    assert torch.allclose(env.task.poi_vel_error(env.state, env.dt), speed, atol=1e-6)
    expected = (weight * torch.exp(-speed.square() / sigma**2)).mean()
    assert float(extras["log"]["reward/poi_vel_precise"]) == pytest.approx(float(expected), rel=1e-4)
    env.close()


def test_a_moving_target_counts_its_own_velocity():
    env = _env("writing", (3.0, 0.2))
    env.task.speed[:] = 0.25  # the lead-in: the target leaves the wrist at 0.25 m/s
    err = env.task.poi_vel_error(env.state, env.dt)
    wrist_speed = env.state.body_lin_vel_w[:, WRIST].norm(dim=-1)
    assert bool(((err - 0.25).abs() <= wrist_speed + 1e-5).all())
    env.task.speed[:] = 1e-6
    assert torch.allclose(env.task.poi_vel_error(env.state, env.dt), wrist_speed, atol=1e-4)
    env.close()


@pytest.mark.parametrize("bad", [(-1.0, 0.2), (1.0, 0.0)])
def test_a_bad_kernel_is_refused(bad):
    with pytest.raises(ValueError, match="poi-vel-precision"):
        resolve_config(Stage3Args(preset="cpu", poi_vel_precision=bad), "stage3")
    with pytest.raises(ValueError, match="poi_vel_precision"):
        _env("reach", bad)


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_poi_vel_precision[0] == 0.0
    cfg = resolve_config(Stage3Args(preset="cpu", poi_vel_precision=(3.0, 0.2)), "stage3")
    assert cfg.stage3_poi_vel_precision == (3.0, 0.2)
