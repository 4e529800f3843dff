"""Stage 3's ``--no-end-on-success``: reach episodes run to their time limit, as table 2 scores them."""

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.cli import Stage3Args
from trainer.config import train_config
from trainer.config_from_args import resolve_config
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3
from trainer.tasks.reach import ReachTask


def _stage_env(task: str, end_on_success: bool):
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    cfg = train_config("tiny").replace(stage3_end_on_success=end_on_success)
    return Stage3(cfg, kp5, task, 0, "cpu", DistInfo(), {}).env


def _first_step(env):
    _, _, done, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    return done.bool(), extras


@pytest.mark.parametrize("end_on_success", [True, False])
def test_a_reach_success_ends_the_episode_only_when_asked(end_on_success):
    env = _stage_env("reach", end_on_success)
    env.task.success_radius = 100.0  # every wrist is within it
    env.task.close_steps[:] = ReachTask.success_steps - 1  # and has been for all but one of the paper's steps
    env.episode_length_buf[:] = 0
    done, extras = _first_step(env)
    if end_on_success:  # as the paper trains: ends, bootstrapped like a time-out
        assert done.all() and extras["time_outs"].bool().all()
    else:  # runs on to its time limit
        assert not done.any() and (env.episode_length_buf == 1).all()
    env.close()


def test_a_word_still_ends_when_it_is_written():
    env = _stage_env("writing", False)
    env.episode_length_buf[:] = 0
    env.task.t[:] = env.task.duration  # the word is done
    done, extras = _first_step(env)
    assert done.all() and extras["time_outs"].bool().all()
    env.close()


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_end_on_success  # as the paper trains
    assert not resolve_config(Stage3Args(preset="cpu", end_on_success=False), "stage3").stage3_end_on_success
