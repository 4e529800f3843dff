"""Stage 3's optional error termination (``--poi-limit M``): off by default; a failure past M when on."""

import pytest

from trainer.cli import Stage3Args
from trainer.config_from_args import resolve_config

from .reach_probe import reach_env, step_with_target_offset


def test_no_error_termination_by_default():
    env = reach_env()
    _, extras = step_with_target_offset(env, 0.3)
    assert "poi_limit" not in extras["termination"]
    env.close()


def test_an_episode_fails_once_the_error_passes_the_limit():
    env = reach_env(poi_limit=0.05)
    _, near = step_with_target_offset(env, 0.0)  # a step after starting on the target: well under 5 cm
    assert not near["termination"]["poi_limit"].any()
    assert not near["episodes"]["failed"].any()
    _, far = step_with_target_offset(env, 0.2)
    over = far["tracking_error"]["poi_pos"] > 0.05
    assert over.all()
    assert far["termination"]["poi_limit"].all()
    assert far["episodes"]["failed"].all()  # a failure: not a time-out, so PPO does not bootstrap it
    assert not far["time_outs"].any()
    assert (env.episode_length_buf == 0).all()  # every env started a new episode
    env.close()


@pytest.mark.parametrize("bad", [-0.05, float("nan")])
def test_a_bad_limit_is_refused(bad):
    with pytest.raises(ValueError, match="poi-limit"):
        resolve_config(Stage3Args(preset="cpu", poi_limit=bad), "stage3")
    with pytest.raises(ValueError, match="poi_limit"):
        reach_env(poi_limit=bad)


def test_the_option_reaches_the_config():
    assert resolve_config(Stage3Args(preset="paper"), "stage3").stage3_poi_limit == 0.0  # the paper: none
    assert resolve_config(Stage3Args(preset="cpu", poi_limit=0.05), "stage3").stage3_poi_limit == 0.05
