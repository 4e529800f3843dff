"""Training configuration: tracking env, rewards, domain randomisation, PPO, presets (paper / cpu / tiny)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


def check_reward_term(option: str, term: tuple[float, float], scale: str = "sigma") -> tuple[float, float]:
    """A (weight, scale) reward term, e.g. a tracking kernel ``w * exp(-e^2 / sigma^2)``: the weight at least 0,
    the scale (``sigma``, or a penalty's ``threshold``) positive."""
    weight, width = term
    if weight < 0 or width <= 0:
        raise ValueError(f"{option} needs a weight of at least 0 and a positive {scale}, got {tuple(term)}")
    return (float(weight), float(width))


@dataclass(frozen=True)
class RewardConfig:
    """Teacher reward weights and kernel widths (paper table A.2). Tracking terms are w * exp(-e^2 / sigma^2)."""

    anchor_pos: tuple[float, float] = (2.0, 0.30)
    """(weight, sigma) world-frame anchor (torso) position."""
    anchor_ori: tuple[float, float] = (1.0, 0.40)
    """(weight, sigma) world-frame anchor orientation (rotation angle, rad)."""
    anchor_lin_vel: tuple[float, float] = (3.0, 1.00)
    """(weight, sigma) world-frame anchor linear velocity."""
    body_pos: tuple[float, float] = (1.0, 0.30)
    """(weight, sigma) anchor-relative positions of the 14 tracking bodies."""
    body_ori: tuple[float, float] = (1.0, 0.40)
    """(weight, sigma) anchor-relative orientations of the 14 tracking bodies."""
    body_lin_vel: tuple[float, float] = (1.5, 1.00)
    """(weight, sigma) world-frame linear velocities of the 14 tracking bodies."""
    body_ang_vel: tuple[float, float] = (1.5, 3.14)
    """(weight, sigma) world-frame angular velocities of the 14 tracking bodies."""
    ext_pos: tuple[float, float] = (1.0, 0.50)
    """(weight, sigma) world-frame positions of the teleop extension points (head, palms, feet, elbows, knees)."""
    vr3_pos: tuple[float, float] = (0.5, 0.50)
    """(weight, sigma) world-frame positions of head + both palms (the VR 3-point set)."""
    feet_pos: tuple[float, float] = (1.0, 0.50)
    """(weight, sigma) world-frame positions of the foot sites."""
    ext_ori: tuple[float, float] = (0.5, 0.50)
    """(weight, sigma) world-frame orientations of the extension bodies."""
    ext_ang_vel: tuple[float, float] = (0.5, 3.14)
    """(weight, sigma) world-frame angular velocities of the extension bodies."""
    ext_lin_vel: tuple[float, float] = (0.5, 1.00)
    """(weight, sigma) world-frame linear velocities of the extension points."""
    joint_pos: tuple[float, float] = (0.0, 0.30)
    """(weight, sigma) joint angles against the reference's (rad, averaged over the 29 joints). Not in table
    A.2, off in every preset (``--joint-pos-reward W SIGMA`` turns it on): the body terms barely see a joint
    twisted about a straight limb (hip yaw, waist yaw, wrist roll), and our short runs left such joints 0.5-1
    rad off; at weight 1 it did not measurably help within 850 iterations (docs/training.md, run 7)."""
    undesired_contacts: float = -0.05
    """Per body other than feet/wrists whose contact force exceeds 1 N."""
    action_rate: float = -0.10
    """Squared difference of consecutive actions."""
    joint_limit: float = -10.0
    """Sum of joint-position excursions beyond the soft limits (rad)."""
    joint_acc: float = -2.5e-7
    """Squared joint accelerations."""
    joint_torque: float = -1.0e-5
    """Squared joint torques."""
    soft_limit_factor: float = 0.9
    """Soft joint limits: this fraction of each joint's range, centred."""
    scale_by_dt: bool = True
    """Multiply every term by the control dt (as Isaac Lab and mjlab do), so returns are per second."""


@dataclass(frozen=True)
class DomainRandConfig:
    """Domain randomisation and pushes (paper A.4). Applied once per env at start-up, pushes during rollouts."""

    enabled: bool = True
    """Master switch."""
    friction: tuple[float, float] = (0.3, 1.6)
    """Sliding friction range (MuJoCo has one coefficient; the paper's static range is used)."""
    restitution: tuple[float, float] = (0.0, 0.5)
    """Restitution range (mapped to the contact damping ratio)."""
    default_joint_jitter: float = 0.01
    """Per-joint calibration offset of the default pose (rad, uniform +-)."""
    torso_com: tuple[float, float, float] = (0.025, 0.05, 0.05)
    """Torso CoM displacement ranges x, y, z (m, uniform +-)."""
    push_interval: tuple[float, float] = (1.0, 3.0)
    """Seconds between pushes."""
    push_lin_vel: tuple[float, float] = (0.5, 0.2)
    """Push velocity ranges, horizontal and vertical (m/s, uniform +-)."""
    rough_fraction: float = 0.5
    """Fraction of envs on lightly rough terrain."""
    rough_noise: tuple[float, float] = (0.01, 0.03)
    """Height-noise range of the rough terrains (m)."""


@dataclass(frozen=True)
class EnvConfig:
    """The motion-tracking environment."""

    num_envs: int = 4096
    """Parallel environments."""
    episode_length_s: float = 10.0
    """Time limit of an episode (also ends at the end of its clip)."""
    residual_actions: bool = True
    """Teacher PD target = reference joints + scale * action (instead of default + scale * action); the
    distilled student always acts in the absolute space, targets converted exactly."""
    termination_anchor_z: float = 0.25
    """End the episode when the anchor height differs from the reference by more than this (m)."""
    termination_anchor_gravity: float = 0.8
    """... or the anchor's projected-gravity z component differs by more than this."""
    termination_ee_z: float = 0.25
    """... or a wrist/ankle height differs by more than this (m)."""
    rsi_joint_noise: float = 0.05
    """Reference state initialisation: uniform joint-position noise (rad)."""
    rsi_root_pos_noise: tuple[float, float] = (0.05, 0.01)
    """RSI root position noise, horizontal and vertical (m)."""
    rsi_root_rot_noise: float = 0.1
    """RSI root orientation noise (rad, uniform +- about each axis)."""
    rsi_vel_noise: float = 0.2
    """RSI root velocity noise (m/s and rad/s)."""
    sampling_bin_s: float = 1.0
    """Length of a clip segment for failure-weighted sampling."""
    sampling_uniform: float = 0.1
    """Share of the sampling probability spread uniformly over segments."""
    sampling_decay: float = 0.99
    """EMA decay of per-segment failure rates."""
    sampling_power: float = 1.0
    """Draws go with the failure rate raised to this power (1: proportional, as in the paper's adaptive
    sampling; larger values concentrate the draws on the segments that fail most)."""
    hold_fraction: float = 0.0
    """Share of episodes whose reference stops once at a quasi-static frame for a while, then goes on (as a
    studio drag does: the keypoint window goes still); not in the paper, off in every preset
    (:mod:`trainer.reference_clock`)."""
    hold_after_s: tuple[float, float] = (0.5, 3.0)
    """Range of the episode time at which a hold starts (s, uniform; later if the frame then is not still)."""
    hold_duration_s: tuple[float, float] = (1.0, 4.0)
    """Range of a hold's length (s, uniform)."""
    hold_max_speed: float = 0.1
    """A frame may be held when the reference pelvis and both feet move slower than this (m/s)."""
    rewards: RewardConfig = field(default_factory=RewardConfig)
    domain_rand: DomainRandConfig = field(default_factory=DomainRandConfig)
    num_threads: int = 0
    """Physics worker threads of the CPU backend (0: all cores)."""


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyper-parameters (paper A.4 and C.3)."""

    num_steps_per_env: int = 24
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    entropy_coef: float = 0.005
    desired_kl: float = 0.01
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    """'adaptive' (KL-driven) or 'fixed'."""
    gamma: float = 0.99
    lam: float = 0.95
    max_grad_norm: float = 1.0
    value_loss_coef: float = 1.0
    init_noise_std: float = 1.0
    """Initial action std of the Gaussian policy."""
    obs_normalization: bool = True
    """Running mean/std normalisation of actor and critic inputs."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything a stage-1 run needs besides its motions and output folder."""

    preset: str = "paper"
    policy_preset: str = "paper"
    """Network-size preset (anybody_studio.policy.config)."""
    iterations: int = 200_000
    """Stage 1a (teacher) iterations."""
    distill_iterations: int = 200_000
    """Stage 1b iterations."""
    stage2_iterations: int = 10_000
    """Stage 2 iterations."""
    stage3_iterations: int = 50_000
    """Stage 3 iterations per task."""
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    critic_hidden: tuple[int, ...] = (1024, 512, 256, 128)
    """Teacher critic MLP."""
    save_interval: int = 200
    """Iterations between checkpoints."""
    update_threads: int = 0
    """Torch threads of the optimisation step on the CPU (0: all cores; collection always uses one)."""
    distill_unroll: int = 15
    """Stage 1b: gradient unroll length (steps)."""
    distill_smooth_weight: float = 0.1
    """Stage 1b: weight of the latent cosine-smoothness loss."""
    distill_lr: float = 5e-4
    """Stage 1b: learning rate of the student."""
    distill_teacher_mix: tuple[float, float, int] = (1.0, 0.0, 2000)
    """Stage 1b: DAgger beta (prob. that the teacher acts) annealed from [0] to [1] over [2] iterations."""

    stage2_warmup: int = 1000
    """Stage 2 masking phase 1 (all keypoints visible), iterations."""
    stage2_anneal: int = 1000
    """Stage 2 masking phase 2 (keep probability 1.0 -> 0.4), iterations."""
    stage2_teacher_mix: tuple[float, float, int] = (1.0, 0.0, 1000)
    """Stage 2: DAgger beta (prob. that the JC policy acts) annealed from [0] to [1] over [2] iterations."""
    stage2_action_weight: float = 0.05
    """Stage 2: weight lambda_a of the action anchor."""
    stage2_squared_anchor: bool = True
    """Stage 2: squared action anchor ||.||^2 (SPEC) instead of the appendix's unsquared norm."""
    stage2_lr: float = 5e-4
    """Stage 2: learning rate of the KP encoder."""

    stage3_lr: float = 1e-4
    """Stage 3: initial learning rate."""
    stage3_lr_schedule: str = "adaptive"
    """Stage 3: "adaptive" (the KL-adaptive rule of rsl_rl, as in the paper) or "fixed" (stays at stage3_lr)."""
    stage3_critic_lr: float | None = None
    """Stage 3: learning rate of the value net (None: the actor's). Needs the "fixed" schedule (the adaptive rule
    sets every parameter group to one rate; Stage3 refuses the pair)."""
    stage3_prior_kl: float = 0.0
    """Stage 3: weight of KL(pi || prior) in the PPO loss, the prior being the encoder's latent (0: off, as in
    the paper)."""
    stage3_poi_precision: tuple[float, float] = (0.0, 0.05)
    """Stage 3: (weight, sigma) of an extra fine kernel w * exp(-e^2 / sigma^2) on the visible keypoints' world
    position error, beside the task's own terms (weight 0: off, as in the paper, whose kernels are 0.3-0.4 m wide
    and so barely tell 5 cm from 2 cm)."""
    stage3_poi_vel_precision: tuple[float, float] = (0.0, 0.2)
    """Stage 3: (weight, sigma) of the same extra kernel on the visible keypoints' world velocity error (m/s),
    beside the task's own velocity term, whose 1 m/s width barely tells a lagging wrist from a following one
    (weight 0: off, as in the paper)."""
    stage3_poi_tail: tuple[float, float] = (0.0, 0.04)
    """Stage 3: (weight, threshold) of a penalty -w * max(0, e - threshold) on the visible keypoints' world position
    error e (m): the ticks a "within 5 cm throughout" success fails on, which the kernels barely single out
    (weight 0: off, as in the paper)."""
    stage3_poi_limit: float = 0.0
    """Stage 3: end an episode as a failure (not bootstrapped) once the visible keypoints' world position error
    exceeds this (m), e.g. 0.05, writing's "within 5 cm throughout" as a termination (0: off, as in the paper,
    whose writing ends only past 0.5 m RMS)."""
    stage3_far_board_share: float = 0.0
    """Stage 3, writing: share of the training words laid out on a board in the far third of the distance range,
    where the corrector leaves the 5 cm tube most (0: the uniform draw, as in the paper and table 2)."""
    stage3_end_on_success: bool = True
    """Stage 3: end a reach episode at the training success (100 steps within 8 cm, as in the paper); False runs
    it to its time limit, as table 2 scores it (the hold at the end, 2 cm). Writing always ends with its word."""
    stage3_entropy_coef: float = 0.0
    """Stage 3: entropy bonus."""
    stage3_critic_warmup: int = 100
    """Stage 3: iterations with the actor frozen while the critic warms up."""
    stage3_critic_refit: tuple[int, int] = (0, 0)
    """Stage 3: (every, length): after the critic warm-up, each ``every`` live iterations are followed by ``length``
    with the actor frozen again while the critic re-fits the policy it has moved to ((0, 0): off, as in the paper)."""
    stage3_lr_ramp: int = 0
    """Stage 3: iterations after the critic warm-up over which the corrector's learning rate rises linearly to
    stage3_lr (0: off, as in the paper). A warm-started corrector meets a fresh Adam state, whose first steps are
    full-size; the ramp lets its moments settle first. Without a value net rate of its own the critic ramps too."""
    stage3_moment_warmup: int = 0
    """Stage 3: the last iterations of the critic warm-up in which the corrector's gradients fill its Adam moments
    while its rate is held at 0, so a warm start's first real steps meet settled moments (0: off, as in the paper;
    needs stage3_critic_lr, whose parameter group of its own lets the critic keep learning meanwhile)."""
    stage3_actor_ema: float = 0.0
    """Stage 3: decay per live iteration of an exponential moving average of the corrector's weights, which the
    run's checkpoints and final bundle deploy (the live weights keep training; 0: off, as in the paper). At the
    cpu preset's batch a checkpoint's score swings with the last updates' noise; an average over the last
    ~1 / (1 - decay) iterations swings less, though it follows the run's slower drifts (docs/training.md, run 39)."""
    teacher_init_critic_warmup: int = 20
    """Stage 1a with --init: iterations with the warm-started actor frozen while the fresh critic learns."""
    teacher_residual_l2: float = 0.0
    """Stage 1a: weight of the squared PD-target offset (rad^2, summed over the joints) of the mean residual
    action in the PPO loss, a pull toward the reference joints (0: off, as in the paper; trainer/prior_penalty.py)."""
    teacher_residual_joints: str = ""
    """Stage 1a: a regular expression over the joint names; the residual pull applies to the joints it matches
    (re.search; empty: every joint)."""
    teacher_residual_steady: bool = False
    """Stage 1a: the residual pull squares the minibatch's mean residual (the offset every sample shares) instead
    of each sample's."""

    def iterations_for(self, stage: str) -> int:
        """Total iterations of a stage ('teacher', 'distill', 'stage2', 'stage3')."""
        return {
            "teacher": self.iterations,
            "distill": self.distill_iterations,
            "stage2": self.stage2_iterations,
            "stage3": self.stage3_iterations,
        }[stage]

    def replace(self, **changes) -> TrainConfig:
        return dataclasses.replace(self, **changes)


def _cpu() -> TrainConfig:
    return TrainConfig(
        preset="cpu",
        policy_preset="cpu",
        iterations=30_000,
        distill_iterations=3_000,
        stage2_iterations=1_500,
        stage3_iterations=1_000,
        stage2_warmup=200,
        stage2_anneal=200,
        stage2_teacher_mix=(1.0, 0.0, 200),
        stage3_critic_warmup=20,
        # Stage 3 on 6k samples per iteration: without a pull toward the prior, the corrector's weights follow the
        # batches' noise and the policy drifts off the encoder within 20-30 iterations at any actor lr of 3e-5 or
        # more; KL(pi || prior) holds it at lr 1e-4 (docs/training.md, runs 4-5). At 0.3 it also held the reach
        # corrector of a good KP5 where it started (80 iterations, no change); 0.03 let reach and writing improve
        # for 150-480 iterations without a fall (run 16).
        stage3_lr=1e-4,
        stage3_lr_schedule="fixed",
        stage3_prior_kl=0.03,
        stage3_critic_lr=1e-3,
        env=EnvConfig(num_envs=256),
        # 6k samples per iteration make the KL noisy: the adaptive schedule collapses the lr on 2 cores, a fixed
        # 3e-4 learns (measured; see docs/training.md).
        # and a smaller initial action noise keeps the arms from tripping the end-effector termination at once.
        ppo=PPOConfig(learning_rate=3e-4, schedule="fixed", init_noise_std=0.5),
        critic_hidden=(256, 256, 128),
        save_interval=50,
        distill_teacher_mix=(1.0, 0.0, 500),
    )


def _tiny() -> TrainConfig:
    return TrainConfig(
        preset="tiny",
        policy_preset="tiny",
        iterations=3,
        distill_iterations=3,
        stage2_iterations=4,
        stage3_iterations=3,
        stage2_warmup=1,
        stage2_anneal=1,
        stage2_teacher_mix=(1.0, 0.0, 2),
        stage3_critic_warmup=1,
        env=EnvConfig(num_envs=4, episode_length_s=2.0, num_threads=1),
        ppo=PPOConfig(num_steps_per_env=8, num_mini_batches=2, num_learning_epochs=2),
        critic_hidden=(32, 32),
        save_interval=2,
        distill_unroll=4,
        distill_teacher_mix=(1.0, 0.0, 2),
    )


PRESETS = {"paper": TrainConfig, "cpu": _cpu, "tiny": _tiny}


def train_config(preset: str) -> TrainConfig:
    """The named preset."""
    try:
        return PRESETS[preset]()
    except KeyError:
        raise ValueError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}") from None
