"""The critic-only update of frozen-actor iterations (critic warm-ups and re-fits) makes rsl_rl's critic steps."""

import copy

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.config import train_config
from trainer.corpus import load_corpus
from trainer.critic_fit import fits_critic_only, ppo_update, update_critic_only
from trainer.distributed import DistInfo
from trainer.motion_library import MotionLibrary
from trainer.stage1_teacher import TeacherStage
from trainer.stage3 import Stage3


def _stage3(**overrides) -> Stage3:
    cfg = train_config("tiny").replace(**{"stage3_critic_warmup": 2, "stage3_prior_kl": 0.01, **overrides})
    return Stage3(cfg, make_untrained_bundle("tiny", "kp5", seed=1), "reach", 0, "cpu", DistInfo(), {})


def _teacher(small_corpus) -> TeacherStage:
    return TeacherStage(train_config("tiny"), MotionLibrary(load_corpus([small_corpus])), 0, "cpu", DistInfo(), {})


def _assert_same_state(a: torch.nn.Module, b: torch.nn.Module) -> None:
    sa, sb = a.state_dict(), b.state_dict()
    assert sa.keys() == sb.keys()
    for k in sa:
        torch.testing.assert_close(sa[k], sb[k], msg=k)


@pytest.mark.parametrize("stage_name", ["stage3", "teacher"])
def test_the_critic_only_update_makes_rsl_rl_s_steps_with_the_actor_frozen(stage_name, small_corpus):
    stage = _stage3() if stage_name == "stage3" else _teacher(small_corpus)
    stage.alg.actor.requires_grad_(False)
    stage.alg.train_mode()
    stage.collect()
    actor_before = copy.deepcopy(stage.alg.actor.state_dict())
    critic_before = copy.deepcopy(stage.alg.critic.state_dict())
    full = copy.deepcopy(stage.alg)  # the same rollout, nets and optimizer, through rsl_rl's own update
    rng = torch.get_rng_state()  # the minibatches' permutation is drawn first: both updates draw the same one
    full_losses = full.update()
    torch.set_rng_state(rng)
    ours = update_critic_only(stage.alg)

    assert ours.keys() == {"value"} and ours["value"] == pytest.approx(full_losses["value"], rel=1e-5)
    _assert_same_state(stage.alg.critic, full.critic)
    assert any(not torch.equal(v, stage.alg.critic.state_dict()[k]) for k, v in critic_before.items())
    _assert_same_state(stage.alg.actor, full.actor)  # the actor's input statistics move alike (the teacher's)
    if stage_name == "stage3":  # its weights do not move at all
        assert all(torch.equal(v, stage.alg.actor.state_dict()[k]) for k, v in actor_before.items())
    assert stage.alg.storage.step == 0  # cleared for the next rollout, as rsl_rl's update leaves it
    stage.close()


def test_stage3_fits_the_critic_alone_in_the_warm_up_and_runs_ppo_after_it():
    stage = _stage3()
    warm = [stage.iterate() for _ in range(2)]
    assert all(m["stage3/critic_warmup"] == 1.0 and "loss/value" in m for m in warm)
    assert not any("loss/surrogate" in m or "loss/prior_kl" in m for m in warm)
    trained = stage.iterate()
    assert trained["stage3/critic_warmup"] == 0.0 and {"loss/surrogate", "loss/prior_kl"} <= trained.keys()
    stage.close()


def test_the_moment_warm_up_keeps_the_full_update():
    stage = _stage3(stage3_critic_warmup=2, stage3_moment_warmup=1, stage3_lr_schedule="fixed", stage3_critic_lr=1e-3)
    first, moments = stage.iterate(), stage.iterate()
    assert "loss/surrogate" not in first
    assert moments["stage3/moment_warmup"] == 1.0 and "loss/surrogate" in moments  # the corrector's Adam fills
    stage.close()


def test_other_extensions_fall_back_to_rsl_rl_s_update():
    stage = _stage3()
    assert fits_critic_only(stage.alg)
    stage.alg.symmetry = object()  # a real symmetry augmentation would change the critic's minibatches
    assert not fits_critic_only(stage.alg)
    with pytest.raises(ValueError, match="critic-only update"):
        update_critic_only(stage.alg)
    stage.alg.symmetry = None
    stage.alg.rnd = object()
    assert not fits_critic_only(stage.alg)
    stage.alg.rnd = None
    stage.alg.actor.requires_grad_(False)
    stage.collect()
    assert ppo_update(stage.alg, actor_frozen=False).keys() >= {"value", "surrogate"}  # a live actor: rsl_rl's
    stage.close()
