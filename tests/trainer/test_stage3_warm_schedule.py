"""Stage 3's schedule for warm starts: ``--lr-ramp`` (after the critic warm-up the corrector's learning rate rises
linearly to its full value) and ``--moment-warmup`` (the warm-up's last iterations fill the corrector's Adam moments
at rate 0)."""

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.cli import Stage3Args
from trainer.config import train_config
from trainer.config_from_args import resolve_config
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3


def _stage(**overrides) -> Stage3:
    cfg = train_config("tiny").replace(**{"stage3_lr": 1e-3, "stage3_critic_warmup": 2, **overrides})
    return Stage3(cfg, make_untrained_bundle("tiny", "kp5", seed=1), "reach", 0, "cpu", DistInfo(), {})


def test_the_corrector_rate_ramps_after_the_warm_up_and_the_critic_keeps_its_own():
    stage = _stage(stage3_lr_ramp=4, stage3_lr_schedule="fixed", stage3_critic_lr=2e-3)
    rates = [stage.iterate()["policy/lr"] for _ in range(8)]
    assert rates == pytest.approx([1e-3, 1e-3, 2.5e-4, 5e-4, 7.5e-4, 1e-3, 1e-3, 1e-3])
    assert stage.alg.optimizer.param_groups[1]["lr"] == 2e-3
    stage.close()


def test_the_adaptive_rule_waits_for_the_end_of_the_ramp():
    stage = _stage(stage3_lr_ramp=3, stage3_lr_schedule="adaptive")
    seen = []
    for _ in range(6):
        metrics = stage.iterate()
        seen.append((stage.alg.schedule, metrics["policy/lr"]))
    assert [s for s, _ in seen] == ["fixed"] * 5 + ["adaptive"]
    assert [lr for _, lr in seen[2:5]] == pytest.approx([1e-3 / 3, 2e-3 / 3, 1e-3])  # one group: both nets ramp
    assert any(seen[5][1] == pytest.approx(1e-3 * f) for f in (1 / 1.5, 1.0, 1.5))  # the rule starts from the full rate
    stage.close()


def test_without_a_ramp_the_rate_is_full_from_the_first_trained_iteration():
    stage = _stage(stage3_lr_schedule="fixed", stage3_critic_lr=2e-3)
    assert [stage.iterate()["policy/lr"] for _ in range(3)] == pytest.approx([1e-3] * 3)
    stage.close()


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_lr_ramp == 0  # as the paper trains
    assert resolve_config(Stage3Args(preset="cpu", lr_ramp=30), "stage3").stage3_lr_ramp == 30
    with pytest.raises(ValueError, match="lr-ramp"):
        resolve_config(Stage3Args(lr_ramp=-1), "stage3")


def _corrector_state(stage: Stage3) -> tuple[list[torch.Tensor], list[dict]]:
    params = list(stage.corrector.parameters())
    return [p.detach().clone() for p in params], [stage.alg.optimizer.state.get(p, {}) for p in params]


def test_the_moment_warm_up_fills_adam_without_moving_the_corrector():
    stage = _stage(stage3_critic_warmup=3, stage3_moment_warmup=2, stage3_lr_schedule="fixed", stage3_critic_lr=2e-3)
    start, _ = _corrector_state(stage)
    first = stage.iterate()
    _, state = _corrector_state(stage)
    assert first["stage3/moment_warmup"] == 0.0 and not any(state)  # frozen: no gradient reached Adam
    rates = [stage.iterate()["policy/lr"] for _ in range(2)]
    weights, state = _corrector_state(stage)
    assert rates == [0.0, 0.0] and all(torch.equal(a, b) for a, b in zip(start, weights, strict=True))
    assert int(state[0]["step"]) == 2 * stage.cfg.ppo.num_learning_epochs * stage.cfg.ppo.num_mini_batches
    assert any(float(s["exp_avg_sq"].abs().sum()) > 0 for s in state)
    assert stage.alg.optimizer.param_groups[1]["lr"] == 2e-3  # the critic learned at its own rate throughout
    trained = stage.iterate()
    assert trained["stage3/moment_warmup"] == 0.0 and trained["policy/lr"] == pytest.approx(1e-3)
    assert not all(torch.equal(a, b) for a, b in zip(start, _corrector_state(stage)[0], strict=True))
    stage.close()


def test_the_moment_warm_up_needs_a_critic_rate_of_its_own():
    with pytest.raises(ValueError, match="stage3_critic_lr"):
        _stage(stage3_moment_warmup=1, stage3_lr_schedule="adaptive")
    assert resolve_config(Stage3Args(preset="cpu", moment_warmup=40), "stage3").stage3_moment_warmup == 40
    with pytest.raises(ValueError, match="moment-warmup"):
        resolve_config(Stage3Args(moment_warmup=-1), "stage3")


def test_a_resumed_run_takes_the_rate_it_is_given():
    stage = _stage(stage3_lr_schedule="fixed", stage3_critic_lr=2e-3)
    for _ in range(3):
        stage.iterate()
    checkpoint = stage.checkpoint()
    stage.close()
    resumed = _stage(stage3_lr=2.5e-4, stage3_lr_schedule="fixed", stage3_critic_lr=5e-4)
    resumed.restore(checkpoint)
    rates = [group["lr"] for group in resumed.alg.optimizer.param_groups]
    assert rates == pytest.approx([1e-3, 2e-3])  # the checkpoint's rates
    assert resumed.iterate()["policy/lr"] == pytest.approx(2.5e-4)
    assert resumed.alg.optimizer.param_groups[1]["lr"] == 5e-4
    resumed.close()
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_lr == 1e-4
    assert resolve_config(Stage3Args(preset="cpu", lr=1e-5), "stage3").stage3_lr == 1e-5
    with pytest.raises(ValueError, match="--lr must be positive"):
        resolve_config(Stage3Args(lr=0.0), "stage3")


def test_critic_refits_freeze_the_corrector_between_live_phases():
    stage = _stage(stage3_critic_refit=(2, 1), stage3_lr_schedule="fixed", stage3_critic_lr=2e-3)
    frozen, moved = [], []
    for _ in range(8):
        before, _ = _corrector_state(stage)
        frozen.append(stage.iterate()["stage3/critic_warmup"] == 1.0)
        moved.append(not all(torch.equal(a, b) for a, b in zip(before, _corrector_state(stage)[0], strict=True)))
    # warm-up 2, then 2 live and 1 re-fit, repeated
    assert frozen == [True, True, False, False, True, False, False, True]
    assert moved == [not f for f in frozen]
    stage.close()
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_critic_refit == (0, 0)
    assert resolve_config(Stage3Args(preset="cpu", critic_refit=(100, 50)), "stage3").stage3_critic_refit == (100, 50)
    for bad in ((100, 0), (0, 50), (-1, 5)):
        with pytest.raises(ValueError, match="critic-refit"):
            resolve_config(Stage3Args(critic_refit=bad), "stage3")
