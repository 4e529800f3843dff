"""Table 1 end to end on a tiny corpus: exact starts, every row in the report, determinism, bad input."""

import json

import numpy as np
import pytest
import torch

from anybody_studio.policy.bundle import make_untrained_bundle, save_bundle
from trainer.corpus import load_corpus
from trainer.eval.cli import main
from trainer.eval.tables import TRACKING_ROWS
from trainer.eval.tracking import eval_env_config
from trainer.motion_library import MotionLibrary
from trainer.tracking_env import TrackingEnv


def test_the_eval_env_restarts_every_env_exactly_on_its_clip(eval_corpus):
    lib = MotionLibrary(load_corpus([eval_corpus], "val"))
    env = TrackingEnv(eval_env_config(4, 5.0, num_threads=1), lib, seed=0)
    try:
        clip = torch.tensor([0, 1, 2, 1])
        frame = torch.tensor([0, 0, 0, 10])
        env.restart(clip, frame)
        ref = lib.frames(clip, frame)
        torch.testing.assert_close(env.state.body_pos_w, ref.body_pos_w, atol=1e-4, rtol=0)
        assert (env.clip == clip).all() and (env.frame == frame).all() and (env.episode_length_buf == 0).all()
        _, _, _, extras = env.step(torch.zeros(4, 29))
        assert extras["state"].body_pos_w.shape == (4, 30, 3)
        torch.testing.assert_close(extras["reference"].body_pos_w, lib.frames(clip, frame + 1).body_pos_w)
    finally:
        env.close()


@pytest.fixture(scope="module")
def report(eval_corpus, tiny_kp5_bundle, tmp_path_factory):
    out = tmp_path_factory.mktemp("t1")
    args = ["tracking", "--checkpoint", str(tiny_kp5_bundle), "--motions", str(eval_corpus), "--out", str(out),
            "--num-threads", "1", "--bootstrap", "200", "--seed", "5"]  # fmt: skip
    assert main(args) == 0
    return out, args


def test_a_tiny_bundle_produces_a_complete_report(report):
    out, _ = report
    data = json.loads((out / "tracking.json").read_text())
    assert [r["key"] for r in data["rows"]] == [r.key for r in TRACKING_ROWS]
    assert data["num_clips"] == 3 and data["families"] == {"arm_swings": 2, "standing": 1}
    for row in data["rows"]:
        ours = row["ours"]
        assert ours is not None and ours["n"] == 3, row["key"]
        assert 0.0 <= ours["success_rate"] <= 100.0
        assert ours["pos_err_ci"][0] <= ours["pos_err_cm"] <= ours["pos_err_ci"][1]
        assert ours["vel_err"] >= 0.0
        assert set(row["by_family"]) == {"arm_swings", "standing"}
        assert row["paper"]["success_rate"] > 90.0
    single = next(r for r in data["rows"] if r["key"] == "single_wrist")
    assert set(single["by_variant"]) == {"left-wrist", "right-wrist"}
    # 3 clips x (7 KP runs + 2 JC runs); the training-split clip is not evaluated
    assert len(data["episodes"]) == 27 and {e["clip"] for e in data["episodes"]} == {"stand_a", "sway_a", "sway_b"}
    md = (out / "tracking.md").read_text()
    for row in TRACKING_ROWS:
        assert f"| {row.label} | {row.points} |" in md
    assert "### arm_swings" in md and "### standing" in md and "not run" not in md
    for png in ("tracking_modes.png", "tracking_error_over_time.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"({png})" in md
    series = np.load(out / "tracking_series.npz")
    assert len(series["offsets"]) == 28 and series["offsets"][-1] == len(series["pos_err_cm"])
    ticks = np.diff(series["offsets"])
    assert (ticks == [e["ticks"] for e in data["episodes"]]).all()


def test_the_single_wrist_row_averages_left_and_right(report):
    out, _ = report
    data = json.loads((out / "tracking.json").read_text())
    row = next(r for r in data["rows"] if r["key"] == "single_wrist")
    eps = [e for e in data["episodes"] if e["row"] == "single_wrist"]
    assert len(eps) == 6
    assert row["ours"]["pos_err_cm"] == pytest.approx(np.mean([e["pos_err_cm"] for e in eps]))
    assert row["ours"]["success_rate"] == pytest.approx(100 * np.mean([e["success"] for e in eps]))


def test_same_seed_same_numbers(report, tmp_path):
    out, args = report
    again = tmp_path / "again"
    assert main([a if a != str(out) else str(again) for a in args]) == 0
    assert (again / "tracking.json").read_text() == (out / "tracking.json").read_text()


def test_without_a_jc_policy_the_jc_rows_are_marked_not_run(eval_corpus, tmp_path):
    b = make_untrained_bundle("tiny", "kp5", seed=1)
    del b.weights["jc_encoder"]
    path = save_bundle(b, tmp_path / "kp_only.pt")
    out = tmp_path / "out"
    args = ["tracking", "--checkpoint", str(path), "--motions", str(eval_corpus), "--out", str(out),
            "--num-threads", "1", "--bootstrap", "50", "--max-clips", "1"]  # fmt: skip
    assert main(args) == 0
    data = json.loads((out / "tracking.json").read_text())
    ours = {r["key"]: r["ours"] for r in data["rows"]}
    assert ours["jc_privileged"] is None and ours["jc_no_privileged"] is None and ours["full"]["n"] == 1
    assert "not run" in (out / "tracking.md").read_text()


def test_bad_input_fails_with_a_one_line_reason(eval_corpus, tiny_kp5_bundle, tmp_path, capsys):
    base = ["tracking", "--out", str(tmp_path / "o"), "--motions", str(eval_corpus)]
    assert main([*base, "--checkpoint", str(tmp_path / "missing.pt")]) == 2
    assert "no bundle" in capsys.readouterr().err
    jc_only = save_bundle(make_untrained_bundle("tiny", "jc"), tmp_path / "jc.pt")
    assert main([*base, "--checkpoint", str(jc_only)]) == 2
    assert "without a KP5 encoder" in capsys.readouterr().err
    assert main([*base, "--checkpoint", str(tiny_kp5_bundle), "--teacher", str(jc_only)]) == 2
    assert "is a jc bundle, not a teacher" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    args = ["tracking", "--out", str(tmp_path / "o"), "--motions", str(empty), "--checkpoint", str(tiny_kp5_bundle)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1


def _zero_teacher(path, residual: bool = True, bias: dict[str, float] | None = None):
    """A tiny teacher whose action is zero (plus a constant ``bias`` per joint name, in action units): with
    residual actions it commands the reference joints."""
    from anybody_studio.policy.bundle import Bundle
    from anybody_studio.policy.config import policy_config
    from anybody_studio.policy.networks import TeacherActor
    from anybody_studio.robot import facts as F

    cfg = policy_config("tiny")
    teacher = TeacherActor(cfg)
    with torch.no_grad():
        teacher.net[-1].weight.zero_()
        teacher.net[-1].bias.zero_()
        for name, value in (bias or {}).items():
            teacher.net[-1].bias[F.JOINT_NAMES.index(name)] = value
    bundle = Bundle.from_modules("teacher", cfg, {"teacher": teacher}, metadata={"residual_actions": residual})
    return save_bundle(bundle, path)


def test_the_teacher_row_runs_after_table_1_without_a_paper_number(eval_corpus, tiny_kp5_bundle, tmp_path):
    out = tmp_path / "out"
    args = ["tracking", "--checkpoint", str(tiny_kp5_bundle), "--teacher", str(_zero_teacher(tmp_path / "t.pt")),
            "--motions", str(eval_corpus), "--out", str(out), "--num-threads", "1", "--bootstrap", "50"]  # fmt: skip
    assert main(args) == 0
    data = json.loads((out / "tracking.json").read_text())
    assert [r["key"] for r in data["rows"]] == [r.key for r in TRACKING_ROWS] + ["teacher"]
    teacher = data["rows"][-1]
    assert teacher["paper"] is None and teacher["ours"]["n"] == 3
    assert data["checkpoints"]["teacher"]["stage"] == "teacher"
    md = (out / "tracking.md").read_text()
    assert "| Teacher (stage 1a; not in the paper) | -- |" in md and "- Teacher bundle:" in md


def test_the_teacher_residual_is_executed_on_the_reference_joints(eval_corpus, tiny_kp5_bundle, tmp_path):
    from anybody_studio.policy.bundle import load_bundle
    from trainer.eval.tables import POLICIES
    from trainer.eval.tracking import Policies

    lib = MotionLibrary(load_corpus([eval_corpus], "val"))
    env = TrackingEnv(eval_env_config(2, 5.0, num_threads=1), lib, seed=0)
    try:
        obs = env.restart(torch.tensor([1, 2]), torch.tensor([7, 3]))
        kind = torch.full((2,), POLICIES.index("teacher"))
        ref = env.reference().joint_pos
        for residual, expected in ((True, ref), (False, env.default_joint_pos.expand_as(ref))):
            teacher = load_bundle(_zero_teacher(tmp_path / f"t{residual}.pt", residual))
            policies = Policies(load_bundle(tiny_kp5_bundle), None, "cpu", teacher)
            assert policies.available == {"kp", "teacher"}
            action = policies.actions(obs, kind, ref)
            targets = policies.action_offset + policies.action_scale * action
            torch.testing.assert_close(targets, expected, atol=1e-5, rtol=0)
    finally:
        env.close()


def test_rows_selects_what_runs(eval_corpus, tiny_kp5_bundle, tmp_path, capsys):
    out = tmp_path / "out"
    base = ["tracking", "--checkpoint", str(tiny_kp5_bundle), "--motions", str(eval_corpus), "--out", str(out),
            "--num-threads", "1", "--bootstrap", "20", "--max-clips", "1"]  # fmt: skip
    teacher = str(_zero_teacher(tmp_path / "t.pt"))
    assert main([*base, "--rows", "teacher", "torso", "--teacher", teacher]) == 0
    data = json.loads((out / "tracking.json").read_text())
    assert [r["key"] for r in data["rows"]] == ["torso", "teacher"] and len(data["episodes"]) == 2
    assert main([*base, "--rows", "full", "--teacher", teacher]) == 0  # the teacher is not selected: not run
    assert [r["key"] for r in json.loads((out / "tracking.json").read_text())["rows"]] == ["full"]
    assert main([*base, "--rows", "fullbody"]) == 2
    assert "unknown row(s) fullbody; the rows are full, upper" in capsys.readouterr().err
    assert main([*base, "--rows", "teacher"]) == 2
    assert "the teacher row needs --teacher BUNDLE" in capsys.readouterr().err


def test_a_steady_joint_offset_shows_as_the_rows_worst_joint(eval_corpus, tiny_kp5_bundle, tmp_path):
    out = tmp_path / "out"
    base = ["tracking", "--checkpoint", str(tiny_kp5_bundle), "--motions", str(eval_corpus), "--out", str(out),
            "--num-threads", "1", "--bootstrap", "20", "--rows", "teacher", "--teacher"]  # fmt: skip
    errors = {}
    for name, bias in (("zero", {}), ("rolled", {"right_wrist_roll_joint": 2.0})):
        assert main([*base, str(_zero_teacher(tmp_path / f"{name}.pt", bias=bias))]) == 0
        errors[name] = json.loads((out / "tracking.json").read_text())["rows"][0]["joint_error"]
    rolled = errors["rolled"]["per_joint"]
    worst = max(rolled, key=lambda n: rolled[n]["rms"])
    assert worst == "right_wrist_roll_joint" and rolled[worst]["mean"] > 0.3  # 2 x 0.44 rad commanded
    assert errors["zero"]["per_joint"][worst]["rms"] < 0.1
    assert errors["rolled"]["rms_rad"] > errors["zero"]["rms_rad"]
    assert "| Teacher (stage 1a; not in the paper) | " in (out / "tracking.md").read_text().split("Joint-angle")[1]
