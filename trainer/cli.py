"""``anybody-train``: the training stages, headless, resumable.

    anybody-train stage1-teacher --preset cpu --out runs/teacher
    anybody-train stage1-distill --preset cpu --teacher runs/teacher/final.pt --out runs/jc
    anybody-train export runs/kp5/final.pt policy.onnx

Every stage writes RUN_DIR/status.json, tensorboard events in RUN_DIR/events, checkpoints in
RUN_DIR/checkpoints and its product RUN_DIR/final.pt; ``--resume`` continues from the latest checkpoint.
Multi-GPU: ``torchrun --nproc-per-node K -m trainer.cli stage1-teacher --device cuda ...``.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, ClassVar, Literal

import torch
import tyro

from trainer.config_from_args import resolve_config
from trainer.corpus import corpus_info, default_motions, load_corpus
from trainer.distributed import init_distributed
from trainer.run_dir import RunDir


@dataclass(frozen=True)
class StageArgs:
    """Options every stage shares."""

    preset: str = "cpu"
    """Size preset: paper, cpu or tiny."""
    motions: tuple[str, ...] = ()
    """Motion files or folders (any importable format); default: the shipped synthetic corpus."""
    out: Path = Path("runs/run")
    """Run folder (status.json, checkpoints/, events/, final.pt)."""
    iterations: int | None = None
    """Total iterations (default: the preset's); the stage's schedule scales with it."""
    resume: bool = False
    """Continue from RUN_DIR/checkpoints/latest.pt."""
    device: str = "cpu"
    """cpu (native mujoco backend) or cuda (mujoco_warp backend)."""
    num_envs: int | None = None
    """Parallel envs (default: the preset's)."""
    steps_per_env: int | None = None
    """Control ticks each env collects per iteration (default: the preset's, 24); samples per iteration =
    envs x this; the minibatch count stays the preset's, so minibatches grow with it."""
    seed: int = 0
    """Seed of envs, sampling and network initialisation."""
    domain_rand: bool = True
    """Domain randomisation and pushes (paper A.4); --no-domain-rand trains on the nominal robot and flat ground."""


def _setup(args: StageArgs, stage: str):
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        raise SystemExit("error: --device cuda but no CUDA device is available")
    dist, device = init_distributed(args.device)
    if device == "cpu":
        # The physics runs on the backend's worker threads; torch's own thread pool would only fight them (and
        # spins badly when the machine is shared), so the networks run on one thread.
        torch.set_num_threads(1)
    cfg = resolve_config(args, stage)
    motions = list(args.motions) or [str(p) for p in default_motions()]
    run_dir = RunDir(args.out)
    if args.resume and not run_dir.check_resumable() and dist.is_main:
        print(f"--resume: no checkpoint in {run_dir.checkpoints}; starting at iteration 0", flush=True)
    if dist.is_main:
        run_dir.ensure()
        run_dir.write_config({"args": dataclasses.asdict(args), "config": dataclasses.asdict(cfg)})
    meta = {"motions": motions, "corpus": corpus_info(motions), "seed": args.seed, "preset": args.preset,
            "device": device}  # fmt: skip
    return cfg, motions, run_dir, dist, device, meta


@dataclass(frozen=True)
class WarmStartArgs(StageArgs):
    """Options of the stages that can start from an earlier bundle."""

    init: Path | None = None
    """Warm-start the trained networks from a bundle of this stage (e.g. the shipped inference weights);
    optimiser, critic and schedules start fresh. Ignored when --resume finds a checkpoint."""

    def load_init(self):
        from anybody_studio.policy.bundle import load_bundle

        return load_bundle(self.init) if self.init is not None else None


@dataclass(frozen=True)
class TrackingArgs(WarmStartArgs):
    """Options of the stages that train on reference clips (1a, 1b, 2)."""

    hold_fraction: float | None = None
    """Share of episodes whose reference stops once at a still frame for 1-4 s and then goes on, as a studio
    drag leaves the keypoints (default: the preset's, 0; not in the paper)."""
    sampling_power: float | None = None
    """Start draws go with each 1 s segment's failure rate raised to this power (default 1: proportional).
    Larger values put more of the samples on the clips that fail most. In 1b and 2 the failures are those of
    the executed (teacher's or student's) actions."""


@dataclass(frozen=True)
class TeacherArgs(TrackingArgs):
    """Stage 1a: train the privileged teacher tracker with PPO."""

    config_stage: ClassVar[str] = "teacher"
    """The preset schedule this stage reads (``resolve_config``'s ``stage``)."""

    out: Path = Path("runs/teacher")
    """Run folder (status.json, checkpoints/, events/, final.pt)."""
    critic_warmup: int | None = None
    """With --init: iterations with the warm actor frozen while the fresh critic learns (default: the preset's)."""
    entropy_coef: float | None = None
    """PPO entropy bonus (default: the preset's, 0.005). Adam moves the action std by about lr per step along
    any gradient that stays one-signed, so on small batches the bonus alone can keep raising the std."""
    joint_pos_reward: tuple[float, float] | None = None
    """WEIGHT SIGMA of the joint-angle tracking reward (not in the paper; default: the preset's, off in every
    preset, sigma 0.3 rad); e.g. ``--joint-pos-reward 1 0.3``."""
    residual_l2: float | None = None
    """Weight of a pull toward the reference joints in the PPO loss: the squared PD-target offset (rad^2, summed
    over the joints) of the mean residual action (not in the paper; default off). It removes a twist about a
    straight limb, and also the offsets that hold loaded joints: at 0.01-0.1 survival fell (docs/training.md,
    run 10)."""
    residual_joints: str | None = None
    """A regular expression over the joint names (re.search) limiting --residual-l2 to the joints it matches,
    e.g. ``'yaw|wrist'`` (default: every joint). On those alone it still cost survival (docs/training.md, run 11)."""
    residual_steady: bool = False
    """--residual-l2 squares the minibatch's mean residual per joint, the offset all samples share, so the
    corrections a joint makes in a step (which average out) go unpenalised."""

    def run(self) -> int:
        from trainer.motion_library import MotionLibrary
        from trainer.runner import run_stage
        from trainer.stage1_teacher import TeacherStage

        cfg, motions, run_dir, dist, device, meta = _setup(self, self.config_stage)
        lib = MotionLibrary(load_corpus(motions, "train"), device=device)
        meta["num_clips"], meta["frames"] = lib.num_clips, lib.total_frames
        stage = TeacherStage(cfg, lib, self.seed, device, dist, meta, init=self.load_init())
        return run_stage(stage, run_dir, self.resume, cfg.save_interval, dist)


@dataclass(frozen=True)
class DistillArgs(TrackingArgs):
    """Stage 1b: distil the teacher online into the spherical JC encoder-decoder."""

    config_stage: ClassVar[str] = "distill"
    """The preset schedule this stage reads (``resolve_config``'s ``stage``)."""

    out: Path = Path("runs/jc")
    """Run folder (status.json, checkpoints/, events/, final.pt)."""
    teacher: Path = Path("runs/teacher/final.pt")
    """The stage-1a teacher bundle."""

    def run(self) -> int:
        from anybody_studio.policy.bundle import load_bundle
        from trainer.motion_library import MotionLibrary
        from trainer.runner import run_stage
        from trainer.stage1_distill import DistillStage

        cfg, motions, run_dir, dist, device, meta = _setup(self, self.config_stage)
        teacher = load_bundle(self.teacher)
        lib = MotionLibrary(load_corpus(motions, "train"), device=device)
        meta["teacher"] = str(self.teacher)
        stage = DistillStage(cfg, lib, teacher, self.seed, device, dist, meta, init=self.load_init())
        return run_stage(stage, run_dir, self.resume, cfg.save_interval, dist)


@dataclass(frozen=True)
class Stage2Args(TrackingArgs):
    """Stage 2: distil the KP5 keypoint encoder from the frozen JC encoder (masking curriculum)."""

    config_stage: ClassVar[str] = "stage2"
    """The preset schedule this stage reads (``resolve_config``'s ``stage``)."""

    out: Path = Path("runs/kp5")
    """Run folder (status.json, checkpoints/, events/, final.pt)."""
    jc: Path = Path("runs/jc/final.pt")
    """The stage-1 JC bundle (E and D)."""

    def run(self) -> int:
        from anybody_studio.policy.bundle import load_bundle
        from trainer.motion_library import MotionLibrary
        from trainer.runner import run_stage
        from trainer.stage2 import KeypointStage

        cfg, motions, run_dir, dist, device, meta = _setup(self, self.config_stage)
        jc = load_bundle(self.jc)
        lib = MotionLibrary(load_corpus(motions, "train"), device=device)
        meta["jc"] = str(self.jc)
        stage = KeypointStage(cfg, lib, jc, self.seed, device, dist, meta, init=self.load_init())
        return run_stage(stage, run_dir, self.resume, cfg.save_interval, dist)


@dataclass(frozen=True)
class Stage3Args(WarmStartArgs):
    """Stage 3: residual latent-space PPO for one task on top of the frozen KP5 encoder and decoder."""

    config_stage: ClassVar[str] = "stage3"
    """The preset schedule this stage reads (``resolve_config``'s ``stage``)."""

    task: str = "locomotion"
    """locomotion, writing or reach."""
    out: Path = Path("runs/stage3")
    """Run folder (status.json, checkpoints/, events/, final.pt)."""
    kp5: Path = Path("runs/kp5/final.pt")
    """The stage-2 KP5 bundle."""
    lr: float | None = None
    """Learning rate of the corrector (default: the preset's, 1e-4 in cpu): the adaptive rule's start, or the fixed
    schedule's rate after the ramp, which a resumed run takes from this option, not from its checkpoint."""
    lr_schedule: Literal["adaptive", "fixed"] | None = None
    """PPO learning-rate schedule (default: the preset's: fixed in cpu, KL-adaptive in paper)."""
    critic_lr: float | None = None
    """Learning rate of the value net, with a fixed schedule (default: the preset's: 1e-3 in cpu, the actor's in
    paper; refused with the adaptive schedule)."""
    prior_kl: float | None = None
    """Weight of KL(policy || the encoder's latent) in the PPO loss (default: the preset's; 0 is off)."""
    poi_precision: tuple[float, float] | None = None
    """WEIGHT SIGMA of an extra fine kernel on the visible keypoints' world position error, e.g. 6 0.05
    (default: the preset's; weight 0 is off, as in the paper)."""
    poi_vel_precision: tuple[float, float] | None = None
    """WEIGHT SIGMA of the same kernel on their world velocity error (m/s), e.g. 3 0.2 (default: the preset's;
    weight 0 is off, as in the paper)."""
    poi_tail: tuple[float, float] | None = None
    """WEIGHT THRESHOLD of a penalty WEIGHT x max(0, e - THRESHOLD) on that position error (m), e.g. 200 0.035: the
    ticks near a 5 cm tolerance (default: the preset's; weight 0 is off, as in the paper)."""
    poi_limit: float | None = None
    """End an episode as a failure (not bootstrapped) once that position error exceeds this (m), e.g. 0.05:
    table 2's writing tolerance as a termination (default: the preset's; 0 is off, as in the paper)."""
    far_board_share: float | None = None
    """Writing only: share of the training words laid out on a board in the far third of the distance range, e.g.
    0.5 (default: the preset's; 0 draws the distance uniformly, as in the paper; table 2 always does)."""
    critic_warmup: int | None = None
    """Iterations with the corrector frozen while the fresh critic learns (default: the preset's, at most half the
    run)."""
    critic_refit: tuple[int, int] | None = None
    """EVERY LENGTH: after the critic warm-up, freeze the corrector again for LENGTH iterations after each EVERY
    live ones, so the critic re-fits the policy the actor moved to (default: the preset's, off)."""
    lr_ramp: int | None = None
    """Iterations after the critic warm-up over which the corrector's learning rate rises linearly to its full
    value (default: the preset's; 0 is off, as in the paper). For warm starts, whose Adam state is fresh."""
    moment_warmup: int | None = None
    """The last iterations of the critic warm-up in which the corrector's gradients fill its Adam moments at rate
    0 (default: the preset's; 0 is off, as in the paper). Needs a value-net rate of its own (--critic-lr)."""
    actor_ema: float | None = None
    """Decay per live iteration of a moving average of the corrector's weights, which checkpoints and the final
    bundle deploy, e.g. 0.99 (about the last 100 iterations; default: the preset's, 0, off as in the paper)."""
    end_on_success: bool = True
    """End a reach episode at the training success (100 steps within 8 cm, as in the paper); with
    --no-end-on-success it runs to its time limit, as table 2 scores it (writing always ends with its word)."""

    def run(self) -> int:
        from anybody_studio.policy.bundle import load_bundle
        from trainer.runner import run_stage
        from trainer.stage3 import Stage3

        cfg, _, run_dir, dist, device, meta = _setup(self, self.config_stage)
        kp5 = load_bundle(self.kp5)
        meta.update(kp5=str(self.kp5), task=self.task)
        stage = Stage3(cfg, kp5, self.task, self.seed, device, dist, meta, init=self.load_init())
        return run_stage(stage, run_dir, self.resume, cfg.save_interval, dist)


@dataclass(frozen=True)
class PipelineArgs(StageArgs):
    """Every stage in order (1a, 1b, 2, 3 for each task) in OUT/<stage>; finished stages are skipped, interrupted
    ones resume."""

    out: Path = Path("runs/pipeline")
    """Pipeline folder (one run folder per stage inside)."""
    stage_iterations: tuple[int, int, int, int] | None = None
    """Iterations of 1a, 1b, 2 and 3 (each task), e.g. 1500 400 300 100; default: the preset's. Each stage's
    schedule scales with its length."""
    init_from: Path | None = None
    """Warm-start every stage from the bundles in this folder: a shipped set (<stage>.pt, e.g.
    anybody_studio/policy/default) or an earlier pipeline folder (<stage>/final.pt); stages it lacks start fresh."""
    stages: tuple[str, ...] = ()
    """Run only these stages, in pipeline order: teacher, jc, kp5, stage3 (every task) or stage3-<task>
    (default: all). A stage whose input is not made by a selected stage needs it on disk, e.g. ``--stages jc kp5
    stage3 --jc-args="--teacher anybody_studio/policy/default/teacher.pt"`` trains the students of a given teacher."""
    teacher_args: str = ""
    """Further options of stage 1a, as its own command takes them, written with "=", e.g.
    ``--teacher-args="--sampling-power 3 --joint-pos-reward 10 1.0"`` (``--out`` and ``--resume`` are the
    pipeline's)."""
    jc_args: str = ""
    """Further options of stage 1b (``stage1-distill``), e.g. ``--jc-args="--sampling-power 3"``."""
    kp5_args: str = ""
    """Further options of stage 2, e.g. ``--kp5-args="--sampling-power 3 --hold-fraction 0.5"``."""
    stage3_args: str = ""
    """Further options of stage 3, for every task, e.g. ``--stage3-args="--no-domain-rand --prior-kl 0.1"``."""

    def run(self) -> int:
        from trainer.pipeline import run_pipeline

        if self.iterations is not None:
            raise ValueError("pipeline: use --stage-iterations (one count per stage), not --iterations")
        if self.stage_iterations is not None and min(self.stage_iterations) < 1:
            raise ValueError(f"--stage-iterations must all be at least 1, got {self.stage_iterations}")
        return run_pipeline(self, self.out)


@dataclass(frozen=True)
class ExportArgs:
    """Export a deployed bundle (KP5 encoder + decoder [+ corrector]) to ONNX with its metadata."""

    bundle: Annotated[Path, tyro.conf.Positional]
    """The bundle to export."""
    out: Annotated[Path, tyro.conf.Positional]
    """The .onnx file to write."""

    def run(self) -> int:
        from anybody_studio.policy.onnx_export import export_onnx

        export_onnx(self.bundle, self.out)
        print(f"wrote {self.out}")
        return 0


@dataclass(frozen=True)
class CurvesArgs:
    """Plot training curves of run folders (tensorboard events) into one PNG."""

    runs: Annotated[tuple[Path, ...], tyro.conf.Positional]
    """Run folders (each with an events/ folder)."""
    out: Path = Path("curves.png")
    """The PNG to write."""
    tags: tuple[str, ...] = ("train/episode_length", "train/step_reward", "error/body_pos", "train/fail_rate")
    """Scalar tags, one panel each (tags a run lacks are skipped)."""
    window: int = 20
    """Moving-average window (iterations)."""

    def run(self) -> int:
        from trainer.curves import plot_runs

        print(f"wrote {plot_runs(list(self.runs), self.out, self.tags, self.window)}")
        return 0


@dataclass(frozen=True)
class ShipArgs:
    """Copy a pipeline's final bundles (inference weights only) into the studio's default folder."""

    pipeline: Annotated[Path, tyro.conf.Positional]
    """The pipeline folder (OUT of ``anybody-train pipeline``)."""
    out: Path = Path(__file__).resolve().parents[1] / "anybody_studio" / "policy" / "default"
    """Where to write <stage>.pt and manifest.json (default: the package's shipped folder)."""
    pick: tuple[str, ...] = ()
    """STAGE=CHECKPOINT: ship this checkpoint (its inference weights) for STAGE instead of PIPELINE/STAGE/final.pt,
    e.g. ``--pick kp5=runs/kp5/checkpoints/ckpt_000150.pt``."""

    def run(self) -> int:
        from trainer.ship import ship

        picks = {}
        for item in self.pick:
            stage, sep, path = item.partition("=")
            if not sep or not stage or not path:
                raise SystemExit(f"--pick {item!r}: expected STAGE=CHECKPOINT")
            picks[stage] = Path(path)
        for e in ship(self.pipeline, self.out, picks):
            print(f"{e['file']:24s} {e['stage']:8s} iteration {e['iteration']:>6,}  {e['bytes'] / 1e6:.2f} MB")
        print(f"wrote {self.out}")
        return 0


COMMANDS = {
    "stage1-teacher": TeacherArgs,
    "stage1-distill": DistillArgs,
    "stage2": Stage2Args,
    "stage3": Stage3Args,
    "pipeline": PipelineArgs,
    "export": ExportArgs,
    "curves": CurvesArgs,
    "ship": ShipArgs,
}


def main(argv: list[str] | None = None) -> int:
    args = tyro.extras.subcommand_cli_from_dict(COMMANDS, prog="anybody-train", description=__doc__, args=argv)
    try:
        code = args.run()
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        code = 2
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":
    main()
