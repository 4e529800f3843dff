"""What a training job is: the request (:class:`JobSpec`, checked, turned into the trainer's command line), how
the job panel and the REST API show one (:class:`JobInfo`), and the error a bad request gets (:class:`JobError`)."""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

STAGES = ("stage1-teacher", "stage1-distill", "stage2", "stage3", "pipeline")
#: The stage's input bundle option: the teacher for distillation, the JC bundle for stage 2, KP5 for stage 3.
PARENT_OPTION = {"stage1-distill": "--teacher", "stage2": "--jc", "stage3": "--kp5"}
#: Stage-3 tasks (trainer.tasks.TASKS).
TASKS = ("locomotion", "writing", "reach")
PRESETS = ("paper", "cpu", "tiny")
DEVICES = ("cpu", "cuda")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,79}$")


class JobError(Exception):
    """A job request that cannot be done; ``code`` is the HTTP-like status (400, 404, 409)."""

    def __init__(self, message: str, code: int = 400):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class JobSpec:
    """What to train."""

    stage: str
    """One of :data:`STAGES`."""
    preset: str = "cpu"
    """paper, cpu or tiny."""
    motions: tuple[str, ...] = ()
    """Motion files or folders (paths); empty: the trainer's shipped corpus."""
    name: str = ""
    """Run folder name under the runs root (letters, digits, ``._-``); default: ``<stage>-<date>-<time>``."""
    iterations: int | None = None
    """Total iterations (default: the preset's)."""
    num_envs: int | None = None
    """Parallel envs (default: the preset's)."""
    seed: int = 0
    device: str = "cpu"
    parent: str | None = None
    """Input bundle: the teacher's final.pt for stage1-distill, the JC bundle for stage2, KP5 for stage3."""
    task: str = ""
    """Stage 3's task (locomotion, writing or reach; default locomotion)."""

    def validate(self) -> None:
        if self.stage not in STAGES:
            raise JobError(f"unknown stage {self.stage!r}; choose one of {', '.join(STAGES)}")
        if self.preset not in PRESETS:
            raise JobError(f"unknown preset {self.preset!r}; choose one of {', '.join(PRESETS)}")
        if self.device not in DEVICES:
            raise JobError(f"unknown device {self.device!r}; choose one of {', '.join(DEVICES)}")
        if self.name and not _NAME_RE.match(self.name):
            raise JobError(f"job name {self.name!r} must be letters, digits, '.', '_' or '-' (at most 80)")
        for what, v in (("iterations", self.iterations), ("num_envs", self.num_envs)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise JobError(f"{what} must be a positive integer, got {v!r}")
        for m in self.motions:
            if not Path(m).exists():
                raise JobError(f"motions {m} do not exist")
        if self.stage in PARENT_OPTION:
            if not self.parent:
                raise JobError(f"{self.stage} needs its input bundle (parent), e.g. a finished job's final.pt")
            if not Path(self.parent).is_file():
                raise JobError(f"input bundle {self.parent} does not exist")
        elif self.parent:
            raise JobError(f"{self.stage} takes no input bundle")
        if self.task and (self.stage != "stage3" or self.task not in TASKS):
            raise JobError(f"task {self.task!r}: only stage3 takes a task, one of {', '.join(TASKS)}")
        if self.stage == "pipeline" and self.iterations is not None:
            raise JobError("the pipeline runs each stage's preset iteration count; start a stage alone to set it")

    def args(self, out: Path, resume: bool = False) -> list[str]:
        """The trainer command line after the program name."""
        a = [self.stage, "--preset", self.preset]
        if self.motions:
            a += ["--motions", *[str(Path(m).resolve()) for m in self.motions]]
        a += ["--out", str(out), "--seed", str(self.seed), "--device", self.device]
        if self.iterations is not None:
            a += ["--iterations", str(self.iterations)]
        if self.num_envs is not None:
            a += ["--num-envs", str(self.num_envs)]
        if self.parent:
            a += [PARENT_OPTION[self.stage], str(Path(self.parent).resolve())]
        if self.task:
            a += ["--task", self.task]
        return a + (["--resume"] if resume else [])


@dataclass(frozen=True)
class JobInfo:
    """A job as the job panel and the REST API show it."""

    id: str
    """Run folder relative to the runs root (posix)."""
    run_dir: str
    stage: str
    preset: str
    state: str
    """``starting``, ``running``, ``finished``, ``stopped`` or ``failed``."""
    iteration: int
    total: int
    progress: float
    """iteration / total in [0, 1]."""
    steps_per_s: float | None
    eta_s: float | None
    started: float | None
    """time.time() of the latest launch (or the trainer's start)."""
    updated: float | None
    """When the trainer last wrote its status."""
    pid: int | None
    alive: bool
    error: str | None
    """Why it failed (the trainer's reason, or that the process died)."""
    log_tail: str
    """The end of log.txt for failed jobs (empty otherwise; see :meth:`~anybody_studio.server.jobs.JobManager.log_tail`)."""
    final_bundle: str | None
    """The finished stage's bundle (hot-swappable), when it exists."""
    latest_checkpoint: str | None
    metrics: dict = field(default_factory=dict)
    managed: bool = False
    """Started by this studio (has a job.json) rather than from a terminal."""

    @property
    def can_stop(self) -> bool:
        return self.alive

    @property
    def can_resume(self) -> bool:
        """Stopped or failed with a checkpoint (a finished job continues only with more iterations)."""
        return not self.alive and self.state in ("stopped", "failed") and self.latest_checkpoint is not None

    def to_dict(self) -> dict:
        return {**asdict(self), "can_stop": self.can_stop, "can_resume": self.can_resume}
