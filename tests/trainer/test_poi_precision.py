"""Stage 3's optional fine POI kernel (``--poi-precision WEIGHT SIGMA``): off by default, w * exp(-e^2/s^2) when on."""

import pytest
import torch

from anybody_studio.robot import facts as F
from trainer.cli import Stage3Args
from trainer.config_from_args import resolve_config

from .reach_probe import reach_env, reward_with_and_without, step_with_target_offset


def _reach_env(poi_precision=(0.0, 0.05)):
    return reach_env(poi_precision=poi_precision)


def test_the_paper_terms_alone_by_default():
    env = _reach_env()
    _, extras = step_with_target_offset(env, 0.0)
    assert "reward/poi_precise" not in extras["log"] and "reward/poi_pos" in extras["log"]
    env.close()


def test_the_fine_kernel_rewards_closeness_on_its_own_scale():
    weight, sigma = 6.0, 0.05
    env = _reach_env((weight, sigma))
    _, near = step_with_target_offset(env, 0.0)
    err = near["tracking_error"]["poi_pos"]
    expected = (weight * torch.exp(-err.square() / sigma**2)).mean()
    assert float(near["log"]["reward/poi_precise"]) == pytest.approx(float(expected), rel=1e-5)
    assert float(near["log"]["reward/poi_precise"]) > 0.5 * weight  # on the target, a step later: most of it
    _, far = step_with_target_offset(env, 0.25)
    assert float(far["log"]["reward/poi_precise"]) < 0.01 * weight  # 25 cm off: nothing, unlike the 0.4 m kernel
    assert float(far["log"]["reward/poi_pos"]) > 0.5 * 12.0
    env.close()


def test_the_fine_kernel_is_part_of_the_reward():
    gain, term = reward_with_and_without("poi_precision", (0.0, 0.05), (6.0, 0.05), "poi_precise", 0.0)
    assert term > 0
    assert gain == pytest.approx(F.CONTROL_DT * term, rel=1e-4)


@pytest.mark.parametrize("bad", [(-1.0, 0.05), (1.0, 0.0), (1.0, -0.1)])
def test_a_bad_kernel_is_refused(bad):
    with pytest.raises(ValueError, match="poi.precision"):
        resolve_config(Stage3Args(preset="cpu", poi_precision=bad), "stage3")
    with pytest.raises(ValueError, match="poi_precision"):
        _reach_env(bad)


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="paper"), "stage3").stage3_poi_precision[0] == 0.0  # the paper: none
    cfg = resolve_config(Stage3Args(preset="paper", poi_precision=(6.0, 0.05)), "stage3")
    assert cfg.stage3_poi_precision == (6.0, 0.05)
