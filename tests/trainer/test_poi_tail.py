"""Stage 3's optional tail penalty (``--poi-tail WEIGHT THRESHOLD``): off by default, -w * max(0, e - t) when on."""

import pytest

from anybody_studio.robot import facts as F
from trainer.cli import Stage3Args
from trainer.config_from_args import resolve_config

from .reach_probe import reach_env, reward_with_and_without, step_with_target_offset


def _reach_env(poi_tail=(0.0, 0.04)):
    return reach_env(poi_tail=poi_tail)


def test_no_tail_penalty_by_default():
    env = _reach_env()
    _, extras = step_with_target_offset(env, 0.2)
    assert "reward/poi_tail" not in extras["log"]
    env.close()


def test_the_penalty_grows_with_the_error_beyond_the_threshold_only():
    weight, threshold = 200.0, 0.04
    env = _reach_env((weight, threshold))
    _, near = step_with_target_offset(env, 0.0)
    assert float(near["log"]["reward/poi_tail"]) == 0.0  # a step after starting on the target: under 4 cm
    _, far = step_with_target_offset(env, 0.2)
    err = far["tracking_error"]["poi_pos"]
    assert float(err.min()) > threshold
    expected = -(weight * (err - threshold)).mean()
    assert float(far["log"]["reward/poi_tail"]) == pytest.approx(float(expected), rel=1e-5)
    _, farther = step_with_target_offset(env, 0.3)
    assert float(farther["log"]["reward/poi_tail"]) < float(far["log"]["reward/poi_tail"]) - 0.05 * weight
    env.close()


def test_the_penalty_is_part_of_the_reward():
    gain, term = reward_with_and_without("poi_tail", (0.0, 0.04), (200.0, 0.04), "poi_tail", 0.2)
    assert term < 0
    assert gain == pytest.approx(F.CONTROL_DT * term, rel=1e-4)


@pytest.mark.parametrize("bad", [(-1.0, 0.04), (1.0, 0.0), (1.0, -0.1)])
def test_a_bad_penalty_is_refused(bad):
    with pytest.raises(ValueError, match="poi-tail.*threshold"):
        resolve_config(Stage3Args(preset="cpu", poi_tail=bad), "stage3")
    with pytest.raises(ValueError, match="poi_tail"):
        _reach_env(bad)


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="paper"), "stage3").stage3_poi_tail[0] == 0.0  # the paper: none
    assert resolve_config(Stage3Args(preset="cpu", poi_tail=(200.0, 0.035)), "stage3").stage3_poi_tail == (200.0, 0.035)
