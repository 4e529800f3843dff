"""Survival from many starts: window placement, and a collapsing policy failing where a steady one lives."""

import json

import pytest

from trainer.eval.cli import main
from trainer.eval.survival import window_starts

from .test_tracking import _zero_teacher


def test_windows_start_every_step_while_a_whole_window_fits():
    assert window_starts([50, 60, 20], every=12, window=25) == [
        (0, 0),
        (0, 12),
        (0, 24),
        (1, 0),
        (1, 12),
        (1, 24),
        (2, 0),
    ]
    with pytest.raises(ValueError, match="at least one control tick"):
        window_starts([50], every=0, window=25)


def test_a_collapsing_teacher_fails_windows_a_steady_one_lives_through(eval_corpus, tiny_kp5_bundle, tmp_path):
    out = tmp_path / "out"
    base = ["survival", "--checkpoint", str(tiny_kp5_bundle), "--motions", str(eval_corpus), "--out", str(out),
            "--num-threads", "1", "--every", "0.24", "--window", "0.5", "--rows", "teacher", "--teacher"]  # fmt: skip
    failed = {}
    knees = {
        "left_knee_joint": 6.0,
        "right_knee_joint": 6.0,
        "left_hip_pitch_joint": -4.0,
        "right_hip_pitch_joint": -4.0,
    }
    for name, bias in (("steady", {}), ("collapsing", knees)):
        assert main([*base, str(_zero_teacher(tmp_path / f"{name}.pt", bias=bias))]) == 0
        data = json.loads((out / "survival.json").read_text())
        (row,) = data["rows"]
        assert row["key"] == "teacher" and row["windows"] == 8  # 3 + 3 + 2 windows of the three val clips
        assert set(row["by_clip"]) == {"stand_a", "sway_a", "sway_b"}
        failed[name] = row["failed"]
    assert failed["steady"] < 0.5 < failed["collapsing"]
    md = (out / "survival.md").read_text()
    assert "| Teacher (stage 1a; not in the paper) | 8 |" in md and "| arm_swings | 5 |" in md


def test_bad_windows_fail_with_a_one_line_reason(eval_corpus, tiny_kp5_bundle, tmp_path, capsys):
    args = ["survival", "--checkpoint", str(tiny_kp5_bundle), "--motions", str(eval_corpus), "--out", str(tmp_path),
            "--window", "0"]  # fmt: skip
    assert main(args) == 2
    assert "--every and --window must be positive" in capsys.readouterr().err
