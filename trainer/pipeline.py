"""``anybody-train pipeline``: 1a -> 1b -> 2 -> 3 (every task) in one run folder, resumable after any stop.

Layout: ``OUT/teacher``, ``OUT/jc``, ``OUT/kp5``, ``OUT/stage3-<task>``. A stage whose ``final.pt`` exists is
skipped; one with checkpoints resumes from them. A stopped or failed stage stops the pipeline. Options of one
stage alone go through ``--teacher-args``, ``--jc-args``, ``--kp5-args`` and ``--stage3-args`` (checked before
anything trains).
"""

from __future__ import annotations

import dataclasses
import shlex
from pathlib import Path

import tyro

from trainer.tasks import TASKS

STAGE_DIRS = ("teacher", "jc", "kp5") + tuple(f"stage3-{t}" for t in TASKS)


def pipeline_commands(args, out: Path) -> list[tuple[str, object]]:
    """(run folder name, stage args) for every stage, in order, sharing ``args``' common options."""
    from trainer.cli import DistillArgs, Stage2Args, Stage3Args, TeacherArgs

    own = ("out", "iterations", "stage_iterations", "init_from", "stages")
    own += ("teacher_args", "jc_args", "kp5_args", "stage3_args")
    common = {f.name: getattr(args, f.name) for f in dataclasses.fields(args) if f.name not in own}
    n1a, n1b, n2, n3 = args.stage_iterations or (None,) * 4

    def init(name: str) -> Path | None:
        return init_bundle(args.init_from, name) if args.init_from is not None else None

    teacher, jc = out / "teacher" / "final.pt", out / "jc" / "final.pt"
    cmds: list[tuple[str, object]] = [
        ("teacher", TeacherArgs(out=out / "teacher", iterations=n1a, init=init("teacher"), **common)),
        ("jc", DistillArgs(out=out / "jc", teacher=teacher, iterations=n1b, init=init("jc"), **common)),
        ("kp5", Stage2Args(out=out / "kp5", jc=jc, iterations=n2, init=init("kp5"), **common)),
    ]
    for task in TASKS:
        name, kp5 = f"stage3-{task}", out / "kp5" / "final.pt"
        cmds.append((name, Stage3Args(out=out / name, task=task, kp5=kp5, iterations=n3, init=init(name), **common)))
    extra = {"teacher": ("--teacher-args", args.teacher_args), "jc": ("--jc-args", args.jc_args),
             "kp5": ("--kp5-args", args.kp5_args)}  # fmt: skip
    return [(name, with_options(a, *extra.get(name, ("--stage3-args", args.stage3_args)))) for name, a in cmds]


def with_options(stage_args, flag: str, text: str):
    """``stage_args`` with the options in ``text`` (the stage's own command-line syntax) applied on top."""
    if not text.strip():
        return stage_args
    try:
        parsed = tyro.cli(type(stage_args), args=shlex.split(text), default=stage_args, console_outputs=False)
    except SystemExit:
        raise ValueError(f"{flag} {text!r}: not options of that stage (its --help lists them)") from None
    if parsed.out != stage_args.out or parsed.resume != stage_args.resume:
        raise ValueError(f"{flag} {text!r}: --out and --resume are the pipeline's, not a stage's")
    return parsed


def init_bundle(folder: Path, name: str) -> Path | None:
    """Stage ``name``'s bundle in a shipped set (``<name>.pt``) or a pipeline folder (``<name>/final.pt``)."""
    if not Path(folder).is_dir():
        raise FileNotFoundError(f"--init-from {folder}: no such folder")
    for path in (Path(folder) / f"{name}.pt", Path(folder) / name / "final.pt"):
        if path.is_file():
            return path
    return None


def selected_stages(commands: list[tuple[str, object]], stages: tuple[str, ...]) -> list[tuple[str, object]]:
    """The ``commands`` that ``stages`` names (``stage3`` is every task), in pipeline order; each one's input
    bundle must be made by an earlier selected stage or exist already."""
    if not stages:
        return commands
    known = {"stage3", *STAGE_DIRS}
    unknown = [s for s in stages if s not in known]
    if unknown:
        raise ValueError(f"--stages {' '.join(unknown)}: unknown (known: {', '.join(sorted(known))})")
    chosen = [(n, a) for n, a in commands if n in stages or (n.startswith("stage3-") and "stage3" in stages)]
    made: set[Path] = set()
    for name, a in chosen:
        for option in ("teacher", "jc", "kp5"):
            source = getattr(a, option, None)
            if isinstance(source, Path) and source not in made and not source.is_file():
                raise ValueError(
                    f"--stages: {name} needs {source}, which does not exist and no selected stage makes; add the "
                    f"stage that makes it or name a bundle with that stage's --{option} (e.g. through --*-args)"
                )
        made.add(a.out / "final.pt")
    return chosen


def run_pipeline(args, out: Path) -> int:
    from trainer.config_from_args import resolve_config

    commands = selected_stages(pipeline_commands(args, out), args.stages)
    for _, stage_args in commands:  # every stage's options are checked before the first one trains
        resolve_config(stage_args, stage_args.config_stage)
    for name, stage_args in commands:
        run = out / name
        if (run / "final.pt").is_file():
            print(f"[pipeline] {name}: done ({run / 'final.pt'}), skipped", flush=True)
            continue
        resume = (run / "checkpoints" / "latest.pt").is_file()
        print(f"[pipeline] {name}: {'resuming' if resume else 'starting'} in {run}", flush=True)
        code = dataclasses.replace(stage_args, resume=resume).run()
        if code != 0 or not (run / "final.pt").is_file():
            print(f"[pipeline] {name} did not finish; rerun the same command to resume", flush=True)
            return code or 1
    print(f"[pipeline] all stages done in {out}", flush=True)
    return 0
