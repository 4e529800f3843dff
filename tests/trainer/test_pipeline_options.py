"""``pipeline --teacher-args/--jc-args/--kp5-args/--stage3-args``: one stage's own options through the pipeline."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trainer.cli import PipelineArgs, main
from trainer.pipeline import pipeline_commands


def commands(**kw) -> dict:
    args = PipelineArgs(out=Path("/tmp/never-written"), **kw)
    return dict(pipeline_commands(args, args.out))


def test_each_stage_gets_its_own_options_and_keeps_the_common_ones():
    cmds = commands(
        preset="tiny",
        seed=3,
        teacher_args="--sampling-power 3 --joint-pos-reward 10 1.0 --critic-warmup 50",
        jc_args="--sampling-power 2",
        kp5_args="--sampling-power 3 --hold-fraction 0.5",
        stage3_args="--no-domain-rand --prior-kl 0.1",
    )
    teacher, jc, kp5 = cmds["teacher"], cmds["jc"], cmds["kp5"]
    assert (teacher.sampling_power, teacher.joint_pos_reward, teacher.critic_warmup) == (3.0, (10.0, 1.0), 50)
    assert (jc.sampling_power, jc.hold_fraction) == (2.0, None)
    assert (kp5.sampling_power, kp5.hold_fraction) == (3.0, 0.5)
    assert teacher.hold_fraction is None  # the stage-2 holds stay in stage 2
    for name in ("stage3-locomotion", "stage3-writing", "stage3-reach"):
        assert cmds[name].domain_rand is False and cmds[name].prior_kl == 0.1
    # the chain and the common options are untouched
    assert jc.teacher == Path("/tmp/never-written/teacher/final.pt") and kp5.jc.parent.name == "jc"
    assert {c.preset for c in cmds.values()} == {"tiny"} and {c.seed for c in cmds.values()} == {3}
    assert teacher.domain_rand is True


def test_without_stage_options_the_stages_are_the_common_ones():
    cmds = commands(preset="tiny")
    assert cmds["kp5"].hold_fraction is None and cmds["teacher"].sampling_power is None


@pytest.mark.parametrize(
    "flag, text, message",
    [
        ("--kp5-args", "--no-such-option 1", "not options of that stage"),
        ("--jc-args", "--critic-warmup 5", "not options of that stage"),  # a teacher option
        ("--stage3-args", "--out elsewhere", "are the pipeline's"),
        ("--kp5-args", "--hold-fraction 2", "--hold-fraction must be in [0, 1]"),
    ],
)
def test_bad_stage_options_fail_before_anything_trains(small_corpus, tmp_path, capsys, flag, text, message):
    out = tmp_path / "pipe"
    args = ["pipeline", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(out), f"{flag}={text}"]
    assert main(args) == 2
    assert message in capsys.readouterr().err
    assert not (out / "teacher").exists()  # the first stage never started


def test_stages_runs_the_named_stages_on_a_given_input(pipeline_run, small_corpus, tmp_path, capsys):
    out = tmp_path / "students"
    jc = pipeline_run / "jc" / "final.pt"
    args = ["pipeline", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(out),
            "--stage-iterations", "1", "1", "1", "1", "--stages", "kp5", "stage3-reach", f"--kp5-args=--jc {jc}"]  # fmt: skip
    assert main(args) == 0
    assert sorted(p.name for p in out.iterdir()) == ["kp5", "stage3-reach"]
    assert json.loads((out / "kp5" / "config.json").read_text())["args"]["jc"] == str(jc)
    reach = json.loads((out / "stage3-reach" / "config.json").read_text())
    assert reach["args"]["kp5"] == str(out / "kp5" / "final.pt")


def test_stages_without_their_input_or_with_an_unknown_name_are_refused(small_corpus, tmp_path, capsys):
    out = tmp_path / "pipe"
    base = ["pipeline", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(out), "--stages"]
    assert main([*base, "jc", "kp5"]) == 2
    assert f"jc needs {out / 'teacher' / 'final.pt'}, which does not exist" in capsys.readouterr().err
    assert main([*base, "stage2"]) == 2
    assert "--stages stage2: unknown" in capsys.readouterr().err
    assert not out.exists()
