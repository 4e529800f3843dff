"""Stage 3's ``--no-end-on-success``: reach episodes run to their time limit, as table 2 scores them."""

import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.cli import Stage3Args, resolve_config
from trainer.config import train_config
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv


def _reach_env_succeeding_at_once(end_on_success: bool):
    """A reach env whose training success is met on every step (any wrist is within 100 m for 1 step)."""
    decoder = make_untrained_bundle("tiny", "kp5", seed=1).build("decoder")
    env = KeypointTaskEnv(train_config("tiny").env, make_task("reach"), decoder, seed=0,
                          end_on_success=end_on_success)  # fmt: skip
    env.task.success_radius, env.task.success_steps = 100.0, 1
    return env


def _first_step(env):
    _, _, done, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    return done.bool(), extras


def test_by_default_a_success_ends_the_episode_bootstrapped():
    env = _reach_env_succeeding_at_once(True)
    done, extras = _first_step(env)
    assert done.all() and extras["time_outs"].bool().all()  # bootstrapped like a time-out, not a failure
    assert (env.episode_length_buf == 0).all()  # the envs restarted
    env.close()


def test_without_end_on_success_the_episode_goes_on():
    env = _reach_env_succeeding_at_once(False)
    done, _ = _first_step(env)
    assert not done.any()
    assert (env.episode_length_buf == 1).all()
    env.close()


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_end_on_success  # as the paper trains
    assert not resolve_config(Stage3Args(preset="cpu", end_on_success=False), "stage3").stage3_end_on_success
