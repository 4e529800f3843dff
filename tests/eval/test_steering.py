"""anybody-eval steering: drags per mask mode, scored and ranked for picking a checkpoint."""

import json

import pytest

from anybody_studio.editor.mask_modes import FIXED_MASK_MODES
from anybody_studio.policy.bundle import make_untrained_bundle, save_bundle
from anybody_studio.policy.controller import KeypointController
from trainer.eval.cli import main
from trainer.eval.steering import WRIST_OFFSETS, ModeScore, mode_drags, rank, score_mode, steer
from trainer.eval.studio_checks import DragResult


def _drag(error=None, falls=0, offset=(0.2, 0.0, 0.0), followed=None):
    return DragResult("right_wrist", offset, falls, followed if not falls else None, error)


def test_each_mode_drags_only_the_keypoints_it_shows_and_the_left_wrist_mirrors_the_right():
    right, left = mode_drags("right-wrist"), mode_drags("left-wrist")
    assert {k for k, _ in right} == {"right_wrist"} and len(right) == len(WRIST_OFFSETS)
    assert [o for _, o in left] == [(x, -y, z) for _, (x, y, z) in right]
    full = mode_drags("full")
    assert [k for k, _ in full].count("torso") == 6 and len(full) == 2 * len(WRIST_OFFSETS) + 6
    assert {k for k, _ in mode_drags("vr")} == {"torso", "left_wrist", "right_wrist"}
    with pytest.raises(ValueError, match="shows no wrist or torso"):
        mode_drags("both-ankles")
    with pytest.raises(ValueError, match="unknown or random"):
        mode_drags("bernoulli(0.4)")


def test_a_score_counts_falls_and_measures_only_the_drags_that_stood():
    s = score_mode("right-wrist", [_drag(0.10, followed=0.2), _drag(falls=1), _drag(0.30, followed=0.1)])
    assert (s.drags, s.falls) == (3, 1)
    assert s.mean_final_error_m == pytest.approx(0.20) and s.worst_final_error_m == pytest.approx(0.30)
    assert s.mean_followed_share == pytest.approx(0.75)
    fell = score_mode("right-wrist", [_drag(falls=2)])
    assert fell.falls == 1 and fell.mean_final_error_m is None and fell.worst_final_error_m is None


def test_checkpoints_rank_by_falls_first_then_by_mean_error():
    def score(falls, error):
        return [ModeScore("full", 4, falls, error, error, 1.0, ())]

    scores = {"precise_but_falls": score(1, 0.05), "steady": score(0, 0.20), "steadier": score(0, 0.10)}
    assert rank(scores) == ["steadier", "steady", "precise_but_falls"]
    assert rank({"all_fell": score(4, None), "one_fell": score(1, 0.5)}) == ["one_fell", "all_fell"]


class _MaskRecorder(KeypointController):
    """Records the mask the policy is conditioned on at every tick."""

    masks: list = []

    def act(self, *args, **kwargs):
        _MaskRecorder.masks.append(tuple(bool(v) for v in self.mask))
        return super().act(*args, **kwargs)


def test_steering_drags_under_the_mode_it_scores():
    bundle = make_untrained_bundle("tiny")
    _MaskRecorder.masks = []
    # Short drags, released before the untrained robot tips over.
    scores = steer(lambda: _MaskRecorder(bundle), ["right-wrist"], settle_s=0.02, drag_s=0.1, hold_s=0.1)
    assert len(scores) == 1 and scores[0].mode == "right-wrist" and scores[0].drags == len(WRIST_OFFSETS)
    assert {r.keypoint for r in scores[0].results} == {"right_wrist"}
    assert _MaskRecorder.masks and set(_MaskRecorder.masks) == {FIXED_MASK_MODES["right-wrist"]}


def test_cli_ranks_checkpoints_and_refuses_bad_input_before_simulating(tmp_path, capsys):
    bundle = save_bundle(make_untrained_bundle("tiny"), tmp_path / "b.pt")
    out = tmp_path / "o"
    assert main(["steering", "--checkpoint", str(bundle), "--modes", "torso", "--out", str(out)]) == 0
    data = json.loads((out / "steering.json").read_text())
    assert data["ranking"] == [str(bundle)] and data["checkpoints"][str(bundle)][0]["drags"] == 6
    text = (out / "steering.md").read_text()
    assert f"| 1 | 1 | `{bundle}` |" in text and "| torso | torso | +0/+0/-30 |" in text
    assert main(["steering", "--checkpoint", str(bundle), "--modes", "both-ankles", "--out", str(tmp_path / "x")]) == 2
    assert "shows no wrist or torso" in capsys.readouterr().err
    jc = save_bundle(make_untrained_bundle("tiny", "jc"), tmp_path / "jc.pt")
    assert main(["steering", "--checkpoint", str(bundle), str(jc), "--out", str(tmp_path / "x")]) == 2
    assert "without a KP5 encoder" in capsys.readouterr().err and not (tmp_path / "x").exists()
