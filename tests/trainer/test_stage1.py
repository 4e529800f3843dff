"""Tiny runs of stage 1 through the CLI: events, status, checkpoints, resume, SIGTERM, distillation."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from anybody_studio.policy.bundle import load_bundle
from trainer.cli import main


def _status(run):
    return json.loads((run / "status.json").read_text())


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory, small_corpus):
    run = tmp_path_factory.mktemp("runs") / "teacher"
    code = main(["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(run)])
    assert code == 0
    return run


def test_tiny_teacher_writes_events_status_and_bundles(teacher_run):
    st = _status(teacher_run)
    assert st["state"] == "finished" and st["iteration"] == st["total"] == 3
    assert {"reward/anchor_pos", "loss/surrogate", "perf/collect_s", "sampler/mean_failure"} <= set(st["metrics"])
    assert list((teacher_run / "events").glob("events.out.tfevents.*"))
    final = load_bundle(teacher_run / "final.pt")
    assert final.stage == "teacher" and final.iteration == 3 and not final.extra_state
    assert final.metadata["residual_actions"] is True
    latest = load_bundle(teacher_run / "checkpoints" / "latest.pt")
    assert "rsl_rl" in latest.extra_state
    actor = final.build("teacher")
    import torch

    assert actor(torch.zeros(2, 815)).shape == (2, 29)


def test_resume_continues_the_iteration_count(teacher_run, small_corpus):
    code = main(
        ["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(teacher_run),
         "--iterations", "5", "--resume"]
    )  # fmt: skip
    assert code == 0
    st = _status(teacher_run)
    assert st["iteration"] == 5 and st["state"] == "finished"
    assert load_bundle(teacher_run / "final.pt").iteration == 5
    # The curve keeps every iteration once: those before the checkpoint (3) and those after.
    from trainer.curves import read_scalars

    steps = read_scalars(teacher_run, ("perf/steps_per_s",))["perf/steps_per_s"][:, 0]
    assert steps.tolist() == [1, 2, 3, 4, 5]


def test_resume_on_an_empty_folder_starts_at_iteration_zero_and_says_so(tmp_path, small_corpus, capsys):
    run = tmp_path / "new"
    code = main(["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(run), "--resume"])
    assert code == 0
    assert f"no checkpoint in {run / 'checkpoints'}; starting at iteration 0" in capsys.readouterr().out
    assert _status(run)["iteration"] == 3 and load_bundle(run / "final.pt").iteration == 3


def test_resume_from_a_runs_parent_folder_is_refused_untouched(teacher_run, small_corpus, capsys):
    # A pipeline's folder (or any parent of a run) has no checkpoint of its own: --resume there would silently
    # train from scratch beside the real run, so it is refused with the folder to pass, and nothing is written.
    parent = teacher_run.parent
    before = sorted(p.name for p in parent.iterdir())
    code = main(
        ["stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(parent), "--resume"]
    )
    assert code == 2
    assert str(teacher_run) in capsys.readouterr().err
    assert sorted(p.name for p in parent.iterdir()) == before


def test_sigterm_leaves_a_valid_checkpoint(tmp_path, small_corpus):
    run = tmp_path / "sig"
    cmd = [sys.executable, "-m", "trainer.cli", "stage1-teacher", "--preset", "tiny", "--motions", str(small_corpus),
           "--out", str(run), "--iterations", "100000"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ})
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if (run / "status.json").is_file() and _status(run).get("iteration", 0) >= 2:
                break
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()
    st = _status(run)
    assert st["state"] == "stopped" and st["stop_signal"] == "SIGTERM"
    ckpt = load_bundle(run / "checkpoints" / "latest.pt")
    assert ckpt.iteration == st["iteration"] >= 2
    assert not (run / "final.pt").exists()


def test_bad_motions_fail_with_a_reason(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a motion file")
    code = main(["stage1-teacher", "--preset", "tiny", "--motions", str(bad), "--out", str(tmp_path / "r")])
    assert code != 0


def test_tiny_distillation_produces_a_jc_bundle(teacher_run, small_corpus, tmp_path):
    run = tmp_path / "jc"
    code = main(
        ["stage1-distill", "--preset", "tiny", "--motions", str(small_corpus), "--out", str(run),
         "--teacher", str(teacher_run / "final.pt")]
    )  # fmt: skip
    assert code == 0
    st = _status(run)
    assert st["state"] == "finished" and "bc_loss" in st["metrics"]
    jc = load_bundle(run / "final.pt")
    assert jc.stage == "jc" and jc.has("jc_encoder") and jc.has("decoder")
    import torch

    z = jc.build("jc_encoder")(torch.zeros(3, 524))
    torch.testing.assert_close(z.norm(dim=-1), torch.ones(3))


def test_init_warm_starts_the_teacher_exactly(teacher_run, small_corpus, tmp_path):
    import torch

    from trainer.config import train_config
    from trainer.corpus import load_corpus
    from trainer.distributed import DistInfo
    from trainer.motion_library import MotionLibrary
    from trainer.stage1_teacher import TeacherStage

    init = load_bundle(teacher_run / "final.pt")
    lib = MotionLibrary(load_corpus([small_corpus]))
    stage = TeacherStage(train_config("tiny"), lib, 5, "cpu", DistInfo(), {}, init=init)
    obs = torch.randn(7, 815)
    with torch.no_grad():
        ours = stage.alg.actor({"actor": obs})
        expected = init.build("teacher")(obs)
    torch.testing.assert_close(ours, expected, rtol=1e-5, atol=1e-5)
    # The fresh critic learns first: the warm actor does not move during the warm-up.
    before = [p.detach().clone() for p in stage.alg.actor.parameters()]
    metrics = stage.iterate()
    assert metrics["policy/actor_frozen"] == 1.0
    for a, b in zip(before, stage.alg.actor.parameters(), strict=True):
        torch.testing.assert_close(a, b.detach(), rtol=0, atol=0)
    assert stage.final_bundle().metadata["init_iteration"] == init.iteration
    stage.close()


def test_init_continues_at_the_recorded_action_std(teacher_run, small_corpus):
    import pytest
    import torch

    from trainer.config import train_config
    from trainer.corpus import load_corpus
    from trainer.distributed import DistInfo
    from trainer.motion_library import MotionLibrary
    from trainer.stage1_teacher import TeacherStage

    init = load_bundle(teacher_run / "final.pt")
    recorded = init.metadata["action_std"]
    assert len(recorded) == 29 and all(s > 0 for s in recorded)
    lib = MotionLibrary(load_corpus([small_corpus]))
    init.metadata["action_std"] = [0.37 + 0.01 * i for i in range(29)]  # far from the preset's initial 1.0
    stage = TeacherStage(train_config("tiny"), lib, 5, "cpu", DistInfo(), {}, init=init)
    torch.testing.assert_close(
        stage.alg.actor.distribution.std_param.detach(), torch.tensor(init.metadata["action_std"])
    )
    assert stage.final_bundle().metadata["action_std"] == pytest.approx(init.metadata["action_std"])
    stage.close()
    init.metadata["action_std"] = [0.5] * 12
    with pytest.raises(ValueError, match="12 action stds, this env has 29 actions"):
        TeacherStage(train_config("tiny"), lib, 5, "cpu", DistInfo(), {}, init=init)


def _offset_teacher(small_corpus, residual_l2: float, joints: str = ""):
    from dataclasses import replace

    import torch

    from trainer.config import train_config
    from trainer.corpus import load_corpus
    from trainer.distributed import DistInfo
    from trainer.motion_library import MotionLibrary
    from trainer.stage1_teacher import TeacherStage

    torch.manual_seed(0)
    cfg = train_config("tiny").replace(teacher_residual_l2=residual_l2, teacher_residual_joints=joints)
    # a steady input scale, so that the offset measured on one batch follows the weights alone
    cfg = cfg.replace(ppo=replace(cfg.ppo, schedule="fixed", learning_rate=3e-3, obs_normalization=False))
    stage = TeacherStage(cfg, MotionLibrary(load_corpus([small_corpus])), 0, "cpu", DistInfo(), {})
    last = [m for m in stage.alg.actor.mlp.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.bias.fill_(2.0)  # a teacher holding every joint 2 action units off the reference
    return stage


def _mean_offset(stage, obs, joints=slice(None)) -> float:
    """Mean squared PD-target offset (rad^2, summed over ``joints``) of the deterministic actions on ``obs``."""
    import torch

    with torch.no_grad():
        mean = stage.alg.actor(obs)
    return float((mean * stage.env.action_scale)[:, joints].square().sum(-1).mean())


def test_the_residual_pull_brings_the_teachers_offsets_back(small_corpus):
    import pytest

    pulled, free = _offset_teacher(small_corpus, 5.0), _offset_teacher(small_corpus, 0.0)
    obs = pulled.obs.clone()
    start = _mean_offset(pulled, obs)
    assert start == pytest.approx(_mean_offset(free, obs), rel=1e-5) and start > 5
    for stage in (pulled, free):
        for _ in range(4):
            metrics = stage.iterate()
    assert metrics.keys().isdisjoint({"loss/residual_l2", "loss/symmetry"})  # free: no pull, no empty slot
    assert _mean_offset(pulled, obs) < 0.5 * start  # the term reaches PPO's loss and wins over the noise
    assert _mean_offset(free, obs) > 0.8 * start
    assert pulled.iterate()["loss/residual_l2"] > 0
    pulled.close()
    free.close()


def test_the_residual_pull_can_be_limited_to_some_joints(small_corpus):
    import torch

    from anybody_studio.robot import facts as F

    pulled = _offset_teacher(small_corpus, 5.0, joints="yaw")
    yaw = torch.tensor(["yaw" in n for n in F.JOINT_NAMES])
    obs = pulled.obs.clone()
    start_yaw, start_rest = _mean_offset(pulled, obs, yaw), _mean_offset(pulled, obs, ~yaw)
    for _ in range(4):
        pulled.iterate()
    assert _mean_offset(pulled, obs, yaw) < 0.5 * start_yaw  # the selected joints are pulled in
    assert _mean_offset(pulled, obs, ~yaw) > 0.8 * start_rest  # the others keep their offsets
    pulled.close()


def test_the_residual_pull_refuses_an_empty_or_mismatched_selection():
    import pytest

    from trainer.prior_penalty import ResidualL2Loss, joint_selection

    with pytest.raises(ValueError, match="non-empty selection of the 3 joints"):
        ResidualL2Loss(1.0, [0.1, 0.2, 0.3], [False, False, False])
    with pytest.raises(ValueError, match="non-empty selection of the 3 joints"):
        ResidualL2Loss(1.0, [0.1, 0.2, 0.3], [True, False])
    assert joint_selection("^left_", ["left_knee", "right_knee", "left_hip"]) == [True, False, True]


def test_the_steady_residual_pull_ignores_corrections_that_average_out():
    import torch

    from trainer.prior_penalty import ResidualL2Loss

    class Actor:
        output_mean = torch.tensor([[1.0, -2.0], [-1.0, 2.0]])  # two samples' corrections, opposite

    scale = [0.5, 0.1]
    each = ResidualL2Loss(1.0, scale).compute_loss(Actor, None, 2)
    steady = ResidualL2Loss(1.0, scale, steady=True).compute_loss(Actor, None, 2)
    assert float(each) == pytest.approx(0.25 + 0.04) and float(steady) == 0.0
    Actor.output_mean = torch.tensor([[1.0, -2.0], [1.0, -2.0]])  # a shared offset: both forms pull it
    assert float(ResidualL2Loss(1.0, scale, steady=True).compute_loss(Actor, None, 2)) == pytest.approx(0.29)
