"""A tiny reach env whose targets a test places at a chosen offset from the wrist (for the extra POI terms)."""

import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from anybody_studio.robot import facts as F
from trainer.config import train_config
from trainer.tasks import make_task
from trainer.tasks.base import KeypointTaskEnv

WRIST = F.body_index(F.KEYPOINT_BODIES["right_wrist"])


def reach_env(**terms) -> KeypointTaskEnv:
    """The reach env on an untrained tiny decoder, with the extra POI terms ``terms`` (e.g. ``poi_tail=(w, t)``)."""
    kp5 = make_untrained_bundle("tiny", "kp5", seed=1)
    return KeypointTaskEnv(train_config("tiny").env, make_task("reach"), kp5.build("decoder"), seed=0, **terms)


def step_with_target_offset(env: KeypointTaskEnv, offset_m: float):
    """One step with every reach target ``offset_m`` above the wrist's position now: (reward, extras)."""
    env.task.target[:] = env.state.body_pos_w[:, WRIST] + torch.tensor([0.0, 0.0, offset_m])
    _, reward, _, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
    return reward, extras


def reward_with_and_without(option: str, off, on, term: str, offset_m: float) -> tuple[float, float]:
    """(mean reward with ``option=on`` minus with ``option=off``, the logged ``term`` with it) after one step
    at ``offset_m`` from the target, each in a fresh env."""
    rewards = []
    for value in (off, on):
        env = reach_env(**{option: value})
        reward, extras = step_with_target_offset(env, offset_m)
        rewards.append((reward, float(extras["log"].get(f"reward/{term}", 0.0))))
        env.close()
    (plain, _), (with_term, logged) = rewards
    return float((with_term - plain).mean()), logged
