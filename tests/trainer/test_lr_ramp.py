"""Stage 3's ``--lr-ramp``: after the critic warm-up the corrector's learning rate rises linearly to its full value."""

import pytest

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.cli import Stage3Args, resolve_config
from trainer.config import train_config
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3


def _stage(**overrides) -> Stage3:
    cfg = train_config("tiny").replace(stage3_lr=1e-3, stage3_critic_warmup=2, **overrides)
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
