"""Stage 3's ``--actor-ema``: checkpoints deploy a moving average of the corrector's live weights, which survives a
resume, while the live weights keep training."""

import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle
from trainer.cli import Stage3Args
from trainer.config import train_config
from trainer.config_from_args import resolve_config
from trainer.distributed import DistInfo
from trainer.stage3 import Stage3

DECAY = 0.5


def _stage(**overrides) -> Stage3:
    cfg = train_config("tiny").replace(
        **{"stage3_lr": 1e-3, "stage3_critic_warmup": 2, "stage3_lr_schedule": "fixed", **overrides}
    )
    return Stage3(cfg, make_untrained_bundle("tiny", "kp5", seed=1), "reach", 0, "cpu", DistInfo(), {})


def _params(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {n: p.detach().clone() for n, p in module.named_parameters()}


def test_checkpoints_carry_the_average_of_the_live_weights():
    stage = _stage(stage3_actor_ema=DECAY)
    start = _params(stage.corrector)
    for _ in range(2):  # the critic warm-up: nothing moves, nothing is averaged
        stage.iterate()
    assert all(torch.equal(start[n], p) for n, p in _params(stage.deployed_corrector()).items())
    live = []
    for _ in range(3):
        stage.iterate()
        live.append(_params(stage.corrector))
    expected = dict(live[0])  # the first live iteration starts the average
    for weights in live[1:]:
        expected = {n: DECAY * expected[n] + (1 - DECAY) * weights[n] for n in expected}
    deployed = stage.checkpoint().weights["corrector"]
    for name, value in expected.items():
        torch.testing.assert_close(deployed[name], value)
    assert any(not torch.allclose(deployed[n], live[-1][n]) for n in expected)  # not the live weights
    assert stage.final_bundle().weights["corrector"].keys() == deployed.keys()
    stage.close()


def test_a_resumed_run_keeps_its_average_and_one_without_starts_it_at_its_weights():
    stage = _stage(stage3_actor_ema=DECAY)
    for _ in range(4):
        stage.iterate()
    checkpoint = stage.checkpoint()
    averaged = _params(stage.deployed_corrector())
    stage.close()
    resumed = _stage(stage3_actor_ema=DECAY)
    resumed.restore(checkpoint)
    for name, value in _params(resumed.deployed_corrector()).items():
        torch.testing.assert_close(value, averaged[name])
    assert any(not torch.equal(p, averaged[n]) for n, p in _params(resumed.corrector).items())  # live stays live
    resumed.close()

    plain = _stage()
    for _ in range(3):
        plain.iterate()
    checkpoint = plain.checkpoint()
    assert plain.deployed_corrector() is plain.corrector  # off: the live corrector is what deploys
    plain.close()
    switched_on = _stage(stage3_actor_ema=DECAY)
    switched_on.restore(checkpoint)
    for name, value in _params(switched_on.deployed_corrector()).items():
        torch.testing.assert_close(value, checkpoint.weights["corrector"][name])
    switched_on.close()


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="cpu"), "stage3").stage3_actor_ema == 0.0  # off, as the paper trains
    assert resolve_config(Stage3Args(preset="cpu", actor_ema=0.99), "stage3").stage3_actor_ema == 0.99
    for bad in (1.0, -0.1):
        with pytest.raises(ValueError, match="actor-ema"):
            resolve_config(Stage3Args(actor_ema=bad), "stage3")
