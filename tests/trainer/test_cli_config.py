"""--iterations shortens a stage and its schedule together."""

import pytest

from trainer.config import train_config
from trainer.config_from_args import scale_schedule


def test_a_shorter_stage_compresses_its_schedule():
    cfg = train_config("cpu")
    s2 = scale_schedule(cfg, "stage2", cfg.stage2_iterations // 5)
    assert s2.stage2_iterations == 300 and (s2.stage2_warmup, s2.stage2_anneal) == (40, 40)
    assert s2.stage2_teacher_mix == (1.0, 0.0, 40) and s2.distill_teacher_mix == cfg.distill_teacher_mix
    d = scale_schedule(cfg, "distill", cfg.distill_iterations // 10)
    assert d.distill_iterations == 300 and d.distill_teacher_mix == (1.0, 0.0, 50)
    s3 = scale_schedule(cfg, "stage3", 10)
    assert s3.stage3_iterations == 10 and s3.stage3_critic_warmup == 5  # the critic's budget, at most half
    assert scale_schedule(cfg, "stage3", 150).stage3_critic_warmup == cfg.stage3_critic_warmup
    t = scale_schedule(cfg, "teacher", 7)
    assert t.iterations == 7 and t.replace(iterations=cfg.iterations) == cfg


def test_nonpositive_iterations_are_refused():
    with pytest.raises(ValueError, match="at least 1"):
        scale_schedule(train_config("cpu"), "stage2", 0)


def test_command_line_switches_reach_the_config():
    from trainer.cli import DistillArgs, Stage2Args, Stage3Args, TeacherArgs
    from trainer.config_from_args import resolve_config

    assert resolve_config(TeacherArgs(), "teacher").env.domain_rand.enabled
    assert not resolve_config(TeacherArgs(domain_rand=False), "teacher").env.domain_rand.enabled
    paper = resolve_config(Stage3Args(preset="paper"), "stage3")
    assert (paper.stage3_lr_schedule, paper.stage3_critic_lr) == ("adaptive", None)
    cfg = resolve_config(Stage3Args(preset="paper", lr_schedule="fixed", critic_lr=2e-3), "stage3")
    assert (cfg.stage3_lr_schedule, cfg.stage3_critic_lr) == ("fixed", 2e-3)
    assert resolve_config(Stage3Args(preset="paper", prior_kl=0.05), "stage3").stage3_prior_kl == 0.05
    adaptive = resolve_config(Stage3Args(preset="cpu", lr_schedule="adaptive"), "stage3")
    assert adaptive.stage3_critic_lr is None  # the preset's value-net rate is dropped, not refused
    explicit = resolve_config(Stage3Args(preset="cpu", lr_schedule="adaptive", critic_lr=1e-3), "stage3")
    assert explicit.stage3_critic_lr == 1e-3  # kept, so that Stage3 refuses it with a clear error
    assert resolve_config(TeacherArgs(critic_warmup=80), "teacher").teacher_init_critic_warmup == 80
    s3 = resolve_config(Stage3Args(preset="cpu", critic_warmup=60), "stage3")
    assert (s3.stage3_critic_warmup, s3.teacher_init_critic_warmup) == (60, 20)  # the corrector's, not the teacher's
    with pytest.raises(ValueError, match="critic-warmup"):
        resolve_config(Stage3Args(critic_warmup=-1), "stage3")
    assert resolve_config(TeacherArgs(joint_pos_reward=(1.0, 0.3)), "teacher").env.rewards.joint_pos == (1.0, 0.3)
    assert resolve_config(TeacherArgs(preset="paper", joint_pos_reward=(10, 1)), "teacher").env.rewards.joint_pos == (
        10,
        1,
    )
    assert resolve_config(TeacherArgs(entropy_coef=0.0), "teacher").ppo.entropy_coef == 0.0
    assert resolve_config(TeacherArgs(), "teacher").ppo.entropy_coef == 0.005
    with pytest.raises(ValueError, match="entropy-coef"):
        resolve_config(TeacherArgs(entropy_coef=-0.1), "teacher")
    with pytest.raises(ValueError, match="joint-pos-reward"):
        resolve_config(TeacherArgs(joint_pos_reward=(-1.0, 0.3)), "teacher")
    with pytest.raises(ValueError, match="positive sigma"):
        resolve_config(TeacherArgs(joint_pos_reward=(1.0, 0.0)), "teacher")
    assert resolve_config(TeacherArgs(sampling_power=3.0), "teacher").env.sampling_power == 3.0
    assert resolve_config(TeacherArgs(), "teacher").env.sampling_power == 1.0
    assert resolve_config(Stage2Args(sampling_power=3.0), "stage2").env.sampling_power == 3.0
    assert resolve_config(DistillArgs(sampling_power=2.0), "distill").env.sampling_power == 2.0
    with pytest.raises(ValueError, match="sampling-power"):
        resolve_config(TeacherArgs(sampling_power=0.0), "teacher")
    steady = resolve_config(TeacherArgs(residual_l2=0.1, residual_steady=True), "teacher")
    assert steady.teacher_residual_steady and not resolve_config(TeacherArgs(), "teacher").teacher_residual_steady
    with pytest.raises(ValueError, match="residual-steady"):
        resolve_config(TeacherArgs(residual_steady=True), "teacher")
    assert resolve_config(Stage2Args(hold_fraction=0.5), "stage2").env.hold_fraction == 0.5
    assert resolve_config(Stage2Args(), "stage2").env.hold_fraction == 0.0
    with pytest.raises(ValueError, match="hold-fraction"):
        resolve_config(DistillArgs(hold_fraction=1.5), "distill")
    assert resolve_config(TeacherArgs(residual_l2=0.1), "teacher").teacher_residual_l2 == 0.1
    assert resolve_config(TeacherArgs(), "teacher").teacher_residual_l2 == 0.0
    with pytest.raises(ValueError, match="residual-l2"):
        resolve_config(TeacherArgs(residual_l2=-1.0), "teacher")
    pulled = resolve_config(TeacherArgs(residual_l2=0.1, residual_joints="yaw|wrist"), "teacher")
    assert pulled.teacher_residual_joints == "yaw|wrist"
    assert resolve_config(TeacherArgs(), "teacher").teacher_residual_joints == ""
    with pytest.raises(ValueError, match="--residual-joints .*--residual-l2, which is not set"):
        resolve_config(TeacherArgs(residual_joints="yaw"), "teacher")
    with pytest.raises(ValueError, match="--residual-joints: joint pattern 'elbw' matches none"):
        resolve_config(TeacherArgs(residual_l2=0.1, residual_joints="elbw"), "teacher")
    with pytest.raises(ValueError, match="--residual-joints: bad joint pattern"):
        resolve_config(TeacherArgs(residual_l2=0.1, residual_joints="yaw("), "teacher")


def test_steps_per_env_sets_the_rollout_length_of_every_ppo_stage():
    from trainer.cli import Stage3Args, TeacherArgs
    from trainer.config_from_args import resolve_config
    from trainer.distributed import DistInfo
    from trainer.stage1_teacher import rsl_rl_config

    cfg = resolve_config(TeacherArgs(steps_per_env=96), "teacher")
    assert cfg.ppo.num_steps_per_env == 96 and rsl_rl_config(cfg, DistInfo())["num_steps_per_env"] == 96
    assert resolve_config(Stage3Args(steps_per_env=48), "stage3").ppo.num_steps_per_env == 48
    assert resolve_config(Stage3Args(), "stage3").ppo.num_steps_per_env == train_config("cpu").ppo.num_steps_per_env
    with pytest.raises(ValueError, match="--steps-per-env must be at least 1"):
        resolve_config(Stage3Args(steps_per_env=0), "stage3")
