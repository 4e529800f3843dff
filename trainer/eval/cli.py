"""``anybody-eval``: the paper's tables, reproduced on held-out motions.

    anybody-eval tracking --checkpoint runs/kp5/final.pt --jc runs/jc/final.pt --motions motions/synthetic --out eval/t1
    anybody-eval survival --checkpoint runs/kp5/final.pt --teacher runs/teacher/final.pt --split all --out eval/s
    anybody-eval tasks --checkpoint runs/kp5/final.pt --stage3 runs/reach/final.pt runs/writing/final.pt --out eval/t2
    anybody-eval studio --checkpoint runs/kp5/final.pt --out eval/studio
    anybody-eval steering --checkpoint runs/kp5/checkpoints/ckpt_000150.pt runs/kp5/final.pt --out eval/steer
    anybody-eval writing-profile --stage3 runs/writing/final.pt --out eval/wp

Each writes OUT/<table>.md (ours beside the paper), OUT/<table>.json (every number) and PNG plots.
Definitions: docs/evaluation.md.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

import torch
import tyro

from anybody_studio.policy.bundle import BundleError, load_bundle
from trainer.eval.steering import DEFAULT_MODES as DEFAULT_STEERING_MODES


def _bundle_info(path: Path, bundle) -> dict:
    return {"path": str(path), "stage": bundle.stage, "iteration": bundle.iteration, "preset": bundle.config.preset,
            "task": bundle.task}  # fmt: skip


def _load_kp5(path: Path):
    """The bundle at ``path``; a BundleError when it has no KP5 encoder."""
    bundle = load_bundle(path)
    if not bundle.has("kp_encoder"):
        raise BundleError(f"{path} is a {bundle.stage} bundle without a KP5 encoder")
    return bundle


def _progress(label: str):
    def report(done: int, total: int) -> None:
        print(f"[{label}] {done}/{total} episodes", file=sys.stderr, flush=True)

    return report


def _row_policies(args):
    """The selected table-1 rows and the bundles they need: (rows, kp, jc path, jc, teacher or None)."""
    from trainer.eval.tables import select_rows

    rows = select_rows(args.rows, with_teacher=args.teacher is not None)
    kp = _load_kp5(args.checkpoint)
    jc_path = args.jc if args.jc is not None else (args.checkpoint if kp.has("jc_encoder") else None)
    jc = load_bundle(jc_path) if jc_path is not None else None
    run_teacher = args.teacher is not None and (not args.rows or "teacher" in args.rows)
    teacher = load_bundle(args.teacher) if run_teacher else None
    if teacher is not None and not teacher.has("teacher"):
        raise BundleError(f"{args.teacher} is a {teacher.stage} bundle, not a teacher")
    return rows, kp, jc_path, jc, teacher


def _clips(args):
    """(motion paths, clips of the split sorted by name, the first --max-clips of them)."""
    from trainer.corpus import default_motions, load_corpus

    if args.max_clips is not None and args.max_clips < 1:
        raise ValueError("--max-clips must be at least 1")
    motions = list(args.motions) or [str(p) for p in default_motions()]
    clips = sorted(load_corpus(motions, args.split), key=lambda c: c.name)
    return motions, clips[: args.max_clips] if args.max_clips is not None else clips


def _run_config(args) -> dict:
    """The options every evaluation run shares (``trainer.eval.run_config.EvalRunConfig``)."""
    return {"seed": args.seed, "batch_size": args.batch_size, "num_threads": args.num_threads, "device": args.device}


def _checkpoints(args, kp, jc_path, jc, teacher) -> dict:
    return (
        {"kp5": _bundle_info(args.checkpoint, kp)}
        | ({"jc": _bundle_info(jc_path, jc)} if jc is not None else {})
        | ({"teacher": _bundle_info(args.teacher, teacher)} if teacher is not None else {})
    )


@dataclass(frozen=True)
class RowEvalArgs:
    """Options of the evaluations that run table 1's rows on motion clips."""

    checkpoint: Path
    """The stage-2 KP5 bundle (kp_encoder + decoder)."""
    out: Path
    """Output folder (the files each command writes: docs/evaluation.md)."""
    motions: tuple[str, ...] = ()
    """Motion files or folders (default: the shipped synthetic corpus)."""
    jc: Path | None = None
    """The stage-1 JC bundle for the JC rows (default: the KP5 bundle's JC encoder when it has one)."""
    teacher: Path | None = None
    """A stage-1a teacher bundle: adds its row (privileged, not in the paper) after table 1's."""
    split: str = "val"
    """Which clips: val (held out), train or all (manifest split; files without a manifest count as train)."""
    rows: tuple[str, ...] = ()
    """Run only these rows, by key: full, upper, wrists, single_wrist, torso, ankles, jc_privileged,
    jc_no_privileged, teacher (default: every row whose policy is given)."""
    max_clips: int | None = None
    """Evaluate only the first N clips by name (quick runs)."""
    seed: int = 0
    """Seed of the env (and, in tracking, of the bootstrap)."""
    batch_size: int = 256
    """Most envs stepped at once."""
    num_threads: int = 0
    """Physics worker threads (0: all cores)."""
    device: str = "cpu"
    """Torch device of the env and the networks."""


@dataclass(frozen=True)
class TrackingArgs(RowEvalArgs):
    """Table 1: every keypoint command mode with the KP5 bundle, and the JC reference rows."""

    bootstrap: int = 1000
    """Bootstrap resamples of the confidence intervals."""
    plot_clips: int = 3
    """Clips in the error-over-time plot."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from trainer.eval.plots import plot_error_over_time, plot_modes
        from trainer.eval.report import tracking_json, tracking_markdown, write_json
        from trainer.eval.series import write_series
        from trainer.eval.tracking import TrackingEvalConfig, evaluate_tracking

        rows, kp, jc_path, jc, teacher = _row_policies(self)
        motions, clips = _clips(self)
        cfg = TrackingEvalConfig(**_run_config(self), bootstrap=self.bootstrap)
        results = evaluate_tracking(kp, clips, jc, cfg, rows, _progress("tracking"), teacher_bundle=teacher)
        header = {
            "checkpoints": _checkpoints(self, kp, jc_path, jc, teacher),
            "motions": motions,
            "split": self.split,
            "config": dataclasses.asdict(cfg),
        }
        self.out.mkdir(parents=True, exist_ok=True)
        plots = [
            plot_modes(results, self.out / "tracking_modes.png").name,
            plot_error_over_time(results, self.out / "tracking_error_over_time.png", self.plot_clips).name,
        ]
        write_json(self.out / "tracking.json", tracking_json(results, header))
        write_series(self.out / "tracking_series.npz", results)
        atomic_write_text(self.out / "tracking.md", tracking_markdown(results, header, plots))
        print(f"wrote {self.out / 'tracking.md'}")
        return 0


@dataclass(frozen=True)
class SurvivalArgs(RowEvalArgs):
    """Survival from many starts (not in the paper): windows started every few seconds of every clip."""

    every: float = 1.0
    """Seconds between window starts."""
    window: float = 3.0
    """Window length (s)."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from trainer.eval.report import clean_json, write_json
        from trainer.eval.survival import SurvivalConfig, evaluate_survival, survival_json, survival_markdown

        if self.every <= 0 or self.window <= 0:
            raise ValueError("--every and --window must be positive")
        rows, kp, jc_path, jc, teacher = _row_policies(self)
        motions, clips = _clips(self)
        cfg = SurvivalConfig(**_run_config(self), every_s=self.every, window_s=self.window)
        results, seconds = evaluate_survival(kp, clips, rows, cfg, jc, teacher, _progress("survival"))
        header = {"checkpoints": _checkpoints(self, kp, jc_path, jc, teacher), "motions": motions,
                  "split": self.split, "config": dataclasses.asdict(cfg)}  # fmt: skip
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.out / "survival.json", clean_json(survival_json(results, header)))
        atomic_write_text(self.out / "survival.md", survival_markdown(results, header, seconds))
        print(f"wrote {self.out / 'survival.md'}")
        return 0


@dataclass(frozen=True)
class TasksArgs:
    """Table 2: downstream-task success of the stage-2 controller alone and with each stage-3 bundle."""

    checkpoint: Path
    """The stage-2 KP5 bundle (the "w/o RL finetune" column)."""
    out: Path
    """Folder for tasks.md, tasks.json and the PNG plot."""
    stage3: tuple[Path, ...] = ()
    """Stage-3 (residual) bundles; each is evaluated on its own task (the bundle's ``task``)."""
    episodes: int = 200
    """Episodes per table row and policy."""
    baseline: bool = True
    """Run the stage-2 controller alone too (the "w/o RL" column); --no-baseline runs only the stage-3 bundles,
    in half the time, e.g. to compare checkpoints."""
    rows: tuple[str, ...] = ()
    """Run only these rows: reach_open, reach_barrier, reach_low_clearance, reach_container, writing, or a task
    (reach, writing) for all of its rows (default: every row). A row plays the same episodes as in the full table."""
    seed: int = 0
    """Seed of the task envs (same episodes for every policy) and of the bootstrap."""
    batch_size: int = 256
    """Most envs stepped at once."""
    num_threads: int = 0
    """Physics worker threads (0: all cores)."""
    bootstrap: int = 1000
    """Bootstrap resamples of the confidence intervals."""
    device: str = "cpu"
    """Torch device of the env and the networks."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from trainer.eval.plots import plot_tasks
        from trainer.eval.report import write_json
        from trainer.eval.tables import select_task_rows
        from trainer.eval.task_report import tasks_json, tasks_markdown
        from trainer.eval.tasks import TaskEvalConfig, evaluate_tasks

        if self.episodes < 1:
            raise ValueError("--episodes must be at least 1")
        kp = _load_kp5(self.checkpoint)
        finetuned = []
        for path in self.stage3:
            b = load_bundle(path)
            if b.stage != "residual" or not b.has("corrector"):
                raise BundleError(f"{path} is a {b.stage} bundle, not a stage-3 residual bundle")
            finetuned.append((str(path), b))
        rows = select_task_rows(self.rows)
        unused = [str(p) for p, b in finetuned if self.rows and b.task not in {r.task for r in rows}]
        if unused:
            raise ValueError(f"--rows {' '.join(self.rows)} run no row of the task of {', '.join(unused)}")
        cfg = TaskEvalConfig(
            **_run_config(self), episodes=self.episodes, baseline=self.baseline, bootstrap=self.bootstrap
        )

        def progress(row: str, column: str) -> None:
            print(f"[tasks] {row}: {column.replace('_', ' ')} done", file=sys.stderr, flush=True)

        results = evaluate_tasks(kp, finetuned, cfg, kp_label=str(self.checkpoint), rows=rows, progress=progress)
        header = {
            "checkpoints": {
                "kp5": _bundle_info(self.checkpoint, kp),
                "stage3": [_bundle_info(Path(p), b) for p, b in finetuned],
            },  # fmt: skip
            "config": dataclasses.asdict(cfg),
        }
        self.out.mkdir(parents=True, exist_ok=True)
        plots = [plot_tasks(results, self.out / "tasks_success.png").name]
        write_json(self.out / "tasks.json", tasks_json(results, header))
        atomic_write_text(self.out / "tasks.md", tasks_markdown(results, header, plots))
        print(f"wrote {self.out / 'tasks.md'}")
        return 0


@dataclass(frozen=True)
class StudioArgs:
    """The studio checks of a new user, headless: stand with no input; drag a wrist or the torso."""

    checkpoint: Path
    """The bundle the studio runs (default folder: anybody_studio/policy/default/kp5.pt)."""
    out: Path
    """Folder for studio.md and studio.json."""
    stand_seconds: float = 60.0
    """Length of the no-input stand check (simulated seconds)."""
    device: str = "cpu"
    """Torch device of the networks."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from anybody_studio.policy.controller import KeypointController
        from trainer.eval.report import write_json
        from trainer.eval.studio_checks import run_studio_checks, studio_markdown

        if self.stand_seconds <= 0:
            raise ValueError("--stand-seconds must be positive")
        bundle = load_bundle(self.checkpoint)
        checks = run_studio_checks(lambda: KeypointController(bundle, self.device), self.stand_seconds)
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.out / "studio.json", {"checkpoint": _bundle_info(self.checkpoint, bundle), **checks})
        atomic_write_text(self.out / "studio.md", studio_markdown(checks, str(self.checkpoint)))
        print(f"wrote {self.out / 'studio.md'}")
        return 0


@dataclass(frozen=True)
class SteeringArgs:
    """Score and rank checkpoints by many studio drags under chosen mask modes (picking a checkpoint)."""

    checkpoint: tuple[Path, ...]
    """KP5 bundles or stage checkpoints to compare (one or more)."""
    out: Path
    """Folder for steering.md and steering.json."""
    modes: tuple[str, ...] = DEFAULT_STEERING_MODES
    """Mask modes to drag in (fixed modes that show a wrist or the torso)."""
    device: str = "cpu"
    """Torch device of the networks."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from anybody_studio.policy.controller import KeypointController
        from trainer.eval.report import write_json
        from trainer.eval.steering import mode_drags, steer, steering_json, steering_markdown

        if not self.checkpoint:
            raise ValueError("--checkpoint needs at least one bundle")
        for mode in self.modes:
            mode_drags(mode)
        bundles = {str(path): _load_kp5(path) for path in self.checkpoint}
        scores = {}
        for label, bundle in bundles.items():
            scores[label] = steer(lambda b=bundle: KeypointController(b, self.device), self.modes)
            print(f"[steering] {label} done", file=sys.stderr, flush=True)
        header = {"bundles": {label: _bundle_info(Path(label), b) for label, b in bundles.items()}}
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.out / "steering.json", steering_json(scores, header))
        atomic_write_text(self.out / "steering.md", steering_markdown(scores))
        print(f"wrote {self.out / 'steering.md'}")
        return 0


@dataclass(frozen=True)
class WritingProfileArgs:
    """Where a writing corrector's error lies: by phase, near corners or away, by speed, by axis, by frequency."""

    stage3: Path
    """The stage-3 writing bundle (it holds the KP5 encoder and decoder it corrects)."""
    out: Path
    """Folder for writing_profile.md and writing_profile.json."""
    episodes: int = 50
    """Words (table 2's writing row at --seed: its first --episodes episodes)."""
    seed: int = 0
    """Seed of the task envs, as in ``anybody-eval tasks``."""
    batch_size: int = 256
    """Most envs stepped at once."""
    num_threads: int = 0
    """Physics worker threads (0: all cores)."""
    device: str = "cpu"
    """Torch device of the env and the networks."""

    def run(self) -> int:
        from anybody_studio.atomic_io import atomic_write_text
        from trainer.eval.report import write_json
        from trainer.eval.tasks import TaskEvalConfig
        from trainer.eval.writing_profile import writing_profile, writing_profile_markdown, writing_traces

        if self.episodes < 1:
            raise ValueError("--episodes must be at least 1")
        bundle = load_bundle(self.stage3)
        if bundle.stage != "residual" or bundle.task != "writing":
            raise BundleError(f"{self.stage3} is not a stage-3 writing bundle ({bundle.stage}, task {bundle.task!r})")
        cfg = TaskEvalConfig(**_run_config(self), episodes=self.episodes, baseline=False)
        profile = writing_profile(writing_traces(bundle, cfg))
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.out / "writing_profile.json", {"bundle": _bundle_info(self.stage3, bundle), "seed": self.seed,
                                                       **profile})  # fmt: skip
        atomic_write_text(
            self.out / "writing_profile.md", writing_profile_markdown(profile, str(self.stage3), self.seed)
        )
        print(f"wrote {self.out / 'writing_profile.md'}")
        return 0


COMMANDS = {
    "tracking": TrackingArgs,
    "survival": SurvivalArgs,
    "tasks": TasksArgs,
    "studio": StudioArgs,
    "steering": SteeringArgs,
    "writing-profile": WritingProfileArgs,
}


def main(argv: list[str] | None = None) -> int:
    args = tyro.extras.subcommand_cli_from_dict(COMMANDS, prog="anybody-eval", description=__doc__, args=argv)
    if args.device.startswith("cuda") and not torch.cuda.is_available():
        print("error: --device cuda but no CUDA device is available", file=sys.stderr)
        return 2
    if args.device == "cpu":
        torch.set_num_threads(1)  # the physics threads do the work; torch's pool would only fight them
    try:
        return args.run()
    except (FileNotFoundError, ValueError, KeyError, BundleError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
