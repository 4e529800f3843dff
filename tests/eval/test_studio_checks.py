"""anybody-eval studio: the new user's stand and drag checks on the live session."""

import json

import pytest

from anybody_studio.policy.bundle import make_untrained_bundle, save_bundle
from anybody_studio.policy.controller import KeypointController
from anybody_studio.robot.model import build_model
from trainer.eval.cli import main
from trainer.eval.studio_checks import DEFAULT_DRAGS, check_drag, check_stand, studio_markdown


@pytest.fixture(scope="module")
def untrained():
    bundle = make_untrained_bundle("tiny")
    return lambda: KeypointController(bundle)


def test_an_untrained_policy_falls_while_standing_and_each_fall_counts_once(untrained):
    # An untrained policy leaves the G1 on PD alone, which tips over within about 1.5 s; the session then
    # resets it (1 s later) and it falls again.
    result = check_stand(build_model(), untrained, seconds=6.0)
    assert 2 <= result.falls <= 4
    assert 0.0 < result.max_pelvis_drift_m < 10.0


def test_a_drag_that_ends_in_a_fall_reports_no_tracking_numbers(untrained):
    r = check_drag(build_model(), untrained, "right_wrist", (0.1, 0.0, 0.1), settle_s=0.2, drag_s=0.5, hold_s=2.0)
    assert r.falls >= 1 and r.followed_m is None and r.final_error_m is None
    text = studio_markdown({"stand": {"seconds": 1, "falls": 0, "max_pelvis_drift_m": 0.01},
                            "drags": [r.__dict__]}, "b.pt")  # fmt: skip
    assert "| right_wrist | +10/+0/+10 (14) | fell | fell |" in text


def test_a_drag_without_a_fall_measures_how_far_the_keypoint_followed(untrained):
    # Dragging and releasing within the first half second, before the untrained robot tips over.
    r = check_drag(build_model(), untrained, "torso", (0.0, 0.0, 0.0), settle_s=0.02, drag_s=0.1, hold_s=0.1)
    assert r.falls == 0 and abs(r.followed_m) < 0.05 and r.final_error_m < 0.1


def test_cli_writes_the_report_and_refuses_bad_input(tmp_path, capsys):
    bundle = save_bundle(make_untrained_bundle("tiny"), tmp_path / "b.pt")
    assert main(["studio", "--checkpoint", str(bundle), "--out", str(tmp_path / "o"), "--stand-seconds", "2"]) == 0
    data = json.loads((tmp_path / "o" / "studio.json").read_text())
    assert data["stand"]["seconds"] == 2 and len(data["drags"]) == len(DEFAULT_DRAGS)
    assert "Stand, no input, 2 s" in (tmp_path / "o" / "studio.md").read_text()
    assert main(["studio", "--checkpoint", str(bundle), "--out", str(tmp_path / "o"), "--stand-seconds", "0"]) == 2
    assert "--stand-seconds must be positive" in capsys.readouterr().err
