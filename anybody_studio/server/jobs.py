"""Training jobs: ``anybody-train`` stages as background processes, found again from their run folders (no viser).

A job is a run folder under the runs root. Starting one launches ``python -m trainer.cli STAGE --preset P
--motions ... --out RUN_DIR`` (the ``anybody-train`` program) in its own process session, with stdout and
stderr appended to ``RUN_DIR/log.txt``, and writes ``RUN_DIR/job.json`` (what was launched, when, the pid).
Progress and the final state come from the trainer's ``RUN_DIR/status.json`` (``running``, ``finished``,
``stopped``, ``failed``); the live curves from its tensorboard events in ``RUN_DIR/events`` (read
incrementally). Nothing lives only in memory, so jobs outlive the browser tab and the studio: a restarted
studio lists them again, shows their progress and can stop them; runs started from a terminal show up too.

A job whose process is gone while its status still says ``running`` (killed, out of memory, crashed before
writing its state) is reported ``failed`` with its log tail. ``stop`` sends SIGTERM: the trainer finishes its
iteration, writes a checkpoint and marks the run ``stopped``; ``resume`` relaunches it with ``--resume``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict
from pathlib import Path

from anybody_studio.server.job_spec import PARENT_OPTION, STAGES, JobError, JobInfo, JobSpec
from anybody_studio.server.pipeline_status import pipeline_status
from trainer.run_dir import RunDir, atomic_write_text

FINAL_STATES = ("finished", "stopped", "failed")
JOB_FILE = "job.json"
LOG_FILE = "log.txt"
TRAINER_MODULE = "trainer.cli"
#: Curves shown by default: tensorboard tags with these prefixes, plus the throughput.
DEFAULT_CURVE_PREFIXES = ("train/", "loss/")
DEFAULT_CURVE_TAGS = ("perf/steps_per_s",)


def _read_json(path: Path) -> dict:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return d if isinstance(d, dict) else {}


def _num(x) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) else None


def tail(path: Path, lines: int = 40, max_bytes: int = 16384) -> str:
    """The last ``lines`` lines of a text file (empty when missing)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - max_bytes))
            data = f.read()
    except OSError:
        return ""
    text = data.decode("utf-8", "replace").replace("\r", "\n")
    return "\n".join(text.splitlines()[-lines:])


def pid_alive(pid: int | None, marker: str = "trainer") -> bool:
    """Whether ``pid`` is a live process whose command line contains ``marker`` (guards against pid reuse)."""
    if not pid or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    proc = Path(f"/proc/{pid}")
    if not proc.is_dir():
        return True  # no /proc (macOS): trust the signal check
    try:
        stat = (proc / "stat").read_text()
        cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode("utf-8", "replace")
    except OSError:
        return False
    state = stat.rsplit(")", 1)[-1].split()[0] if ")" in stat else ""
    return state not in ("Z", "X") and (marker in cmdline or "anybody-train" in cmdline)


class JobManager:
    """Starts, lists, stops and resumes training jobs under ``runs_root`` (thread-safe)."""

    def __init__(self, runs_root: str | Path, python: str = sys.executable, max_running: int = 1, env=None):
        self.root = Path(runs_root).resolve()
        self.python = python
        self.max_running = int(max_running)
        self.env = dict(os.environ if env is None else env)
        self._procs: dict[str, subprocess.Popen] = {}
        self._curves: dict[str, object] = {}
        self._states: dict[str, str] | None = None
        self._lock = threading.RLock()

    # ------------------------------------------------------------------------------------------ paths
    def run_dir(self, job_id: str) -> Path:
        """The folder of ``job_id``; refuses ids that leave the runs root."""
        rel = Path(str(job_id))
        if not str(job_id) or rel.is_absolute() or any(p in ("..", "") or p.startswith(".") for p in rel.parts):
            raise JobError(f"bad job id {job_id!r}", 400)
        d = (self.root / rel).resolve()
        if not d.is_relative_to(self.root):
            raise JobError(f"bad job id {job_id!r}", 400)
        return d

    def _job_dirs(self) -> list[Path]:
        if not self.root.is_dir():
            return []
        found = []
        for d in sorted(self.root.iterdir()):
            if not d.is_dir() or d.name.startswith("."):
                continue
            if (d / "status.json").is_file() or (d / JOB_FILE).is_file():
                found.append(d)
                continue
            for sub in sorted(d.iterdir()) if os.access(d, os.R_OK) else ():
                if sub.is_dir() and ((sub / "status.json").is_file() or (sub / JOB_FILE).is_file()):
                    found.append(sub)
        return found

    # ------------------------------------------------------------------------------------------ reads
    def list(self) -> list[JobInfo]:
        """Every job under the runs root, most recently started first."""
        jobs = [self._info(d) for d in self._job_dirs()]
        return sorted(jobs, key=lambda j: j.started or 0.0, reverse=True)

    def get(self, job_id: str) -> JobInfo:
        d = self.run_dir(job_id)
        if not ((d / "status.json").is_file() or (d / JOB_FILE).is_file()):
            raise JobError(f"no job {job_id!r}", 404)
        return self._info(d)

    def log_tail(self, job_id: str, lines: int = 40) -> str:
        return tail(self.run_dir(job_id) / LOG_FILE, lines)

    def _alive(self, job_id: str, pid: int | None, job: dict) -> tuple[bool, int | None]:
        """``(alive, exit code if known)``; reaps our own children."""
        with self._lock:
            proc = self._procs.get(job_id)
            if proc is not None and proc.pid == pid:
                code = proc.poll()
                if code is not None:
                    del self._procs[job_id]
                    self._record_exit(job_id, code)
                return code is None, code
        return pid_alive(pid), job.get("exit_code")

    def _record_exit(self, job_id: str, code: int) -> None:
        path = self.run_dir(job_id) / JOB_FILE
        job = _read_json(path)
        if job:
            job["exit_code"] = code
            atomic_write_text(path, json.dumps(job, indent=1))

    def _info(self, d: Path) -> JobInfo:
        job_id = d.relative_to(self.root).as_posix()
        run = RunDir(d)
        job = _read_json(d / JOB_FILE)
        pipeline = job.get("spec", {}).get("stage") == "pipeline"
        status = pipeline_status(d) if pipeline else run.read_status()
        launched = _num(job.get("launched"))
        updated = _num(status.get("updated"))
        stale = launched is not None and (updated is None or updated < launched)  # from before the last launch
        pid = job.get("pid") if stale or not status.get("pid") else status.get("pid")
        alive, exit_code = self._alive(job_id, pid if isinstance(pid, int) else None, job)
        state = status.get("state") if not stale else None
        error = status.get("error") if state == "failed" else None
        if state not in FINAL_STATES:
            if alive:
                state = "running" if state == "running" else "starting"
            else:
                state = "failed"
                code = f" (exit code {exit_code})" if exit_code is not None else ""
                error = f"the trainer process ended without a final state{code}; see its log"
        final = status.get("final_bundle") or (str(run.final_path) if state == "finished" else None)
        latest = status.get("latest_checkpoint") if pipeline else run.latest_path if run.latest_path.is_file() else None
        spec = job.get("spec", {})
        it, total = int(status.get("iteration") or 0), int(status.get("total") or 0)
        info = JobInfo(
            id=job_id,
            run_dir=str(d),
            stage=str(status.get("stage") or spec.get("stage") or "?"),
            preset=str(spec.get("preset") or _read_json(d / "config.json").get("args", {}).get("preset") or "?"),
            state=state,
            iteration=it,
            total=total,
            progress=min(1.0, it / total) if total else 0.0,
            steps_per_s=_num(status.get("steps_per_s")) if not stale else None,
            eta_s=_num(status.get("eta_s")) if state in ("running", "starting") and not stale else None,
            started=launched if launched is not None else _num(status.get("started")),
            updated=updated,
            pid=pid if isinstance(pid, int) else None,
            alive=alive,
            error=error,
            log_tail=tail(d / LOG_FILE) if state == "failed" else "",
            final_bundle=final if final and Path(final).is_file() else None,
            latest_checkpoint=str(latest) if latest else None,
            metrics={k: v for k, v in (status.get("metrics") or {}).items() if _num(v) is not None},
            managed=bool(job),
        )
        return info

    def changes(self) -> list[JobInfo]:
        """Jobs whose state changed since the previous call (the first call only records; for notifications)."""
        jobs = self.list()
        with self._lock:
            previous, self._states = self._states, {j.id: j.state for j in jobs}
        return [] if previous is None else [j for j in jobs if previous.get(j.id) != j.state]

    # --------------------------------------------------------------------------------------- control
    def start(self, spec: JobSpec) -> JobInfo:
        """Launch a new job; raises :class:`JobError` for a bad spec, an existing name or too many jobs."""
        spec.validate()
        with self._lock:
            self._check_capacity()
            name = spec.name or self._default_name(spec.stage)
            d = self.run_dir(name)
            if d.exists():
                raise JobError(f"a run named {name!r} exists already; resume it or pick another name", 409)
            d.mkdir(parents=True)
            spec = JobSpec(**{**asdict(spec), "name": name, "motions": tuple(spec.motions)})
            self._launch(name, d, spec, resume=False)
        return self.get(name)

    def resume(self, job_id: str, iterations: int | None = None) -> JobInfo:
        """Relaunch a stopped or failed job from its latest checkpoint (``iterations``: a new total)."""
        info = self.get(job_id)
        if info.alive:
            raise JobError(f"job {job_id!r} is running", 409)
        if info.state == "finished" and (iterations is None or iterations <= info.total):
            raise JobError(f"job {job_id!r} has finished; resume it with more iterations than {info.total}", 409)
        if info.latest_checkpoint is None:
            raise JobError(f"job {job_id!r} has no checkpoint to resume from", 409)
        spec = self._spec_of(self.run_dir(job_id), info)
        if iterations is not None:
            spec = JobSpec(**{**asdict(spec), "iterations": iterations})
        spec.validate()
        with self._lock:
            self._check_capacity()
            self._launch(job_id, self.run_dir(job_id), spec, resume=True)
        return self.get(job_id)

    def stop(self, job_id: str, force: bool = False) -> JobInfo:
        """SIGTERM (the trainer checkpoints and stops cleanly), or SIGKILL with ``force``."""
        info = self.get(job_id)
        if not info.alive or info.pid is None:
            raise JobError(f"job {job_id!r} is not running ({info.state})", 409)
        sig = signal.SIGKILL if force else signal.SIGTERM
        with self._lock:
            proc = self._procs.get(job_id)
        try:
            if proc is not None and proc.pid == info.pid:
                proc.send_signal(sig)
            else:
                os.kill(info.pid, sig)
        except ProcessLookupError:
            pass
        return self.get(job_id)

    def wait(self, job_id: str, timeout: float) -> JobInfo:
        """Block until the job's process has ended (or ``timeout`` seconds); returns its info."""
        deadline = time.monotonic() + timeout
        while True:
            info = self.get(job_id)
            if not info.alive or time.monotonic() >= deadline:
                return info
            time.sleep(0.2)

    def _check_capacity(self) -> None:
        running = [j.id for j in self.list() if j.alive]
        if len(running) >= self.max_running:
            raise JobError(f"{len(running)} job(s) running ({', '.join(running)}); at most {self.max_running}", 409)

    def _default_name(self, stage: str) -> str:
        base = f"{stage}-{time.strftime('%Y%m%d-%H%M%S')}"
        name, i = base, 1
        while (self.root / name).exists():
            name, i = f"{base}-{i}", i + 1
        return name

    def _spec_of(self, d: Path, info: JobInfo) -> JobSpec:
        """The spec a job was launched with (job.json), or rebuilt from a terminal run's config.json."""
        spec = _read_json(d / JOB_FILE).get("spec")
        if spec:
            return JobSpec(**{**spec, "motions": tuple(spec.get("motions", ()))})
        args = _read_json(d / "config.json").get("args", {})
        if not args or info.stage not in STAGES:
            raise JobError(f"job {info.id!r} has no job.json or config.json to resume from", 409)
        option = PARENT_OPTION.get(info.stage)  # "--teacher" is the ``teacher`` field of the stage's options
        parent = args.get(option.removeprefix("--")) if option else None
        return JobSpec(
            info.stage, args.get("preset", "cpu"), tuple(args.get("motions", ())), d.name, args.get("iterations"),
            args.get("num_envs"), int(args.get("seed", 0)), args.get("device", "cpu"), parent,
            args.get("task", "") if info.stage == "stage3" else "",
        )  # fmt: skip

    def _launch(self, job_id: str, d: Path, spec: JobSpec, resume: bool) -> None:
        cmd = [self.python, "-m", TRAINER_MODULE, *spec.args(d, resume)]
        env = {**self.env, "PYTHONUNBUFFERED": "1"}
        with open(d / LOG_FILE, "ab") as log:
            log.write(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} {' '.join(cmd)}\n".encode())
            log.flush()
            try:
                proc = subprocess.Popen(
                    cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                    start_new_session=True,  # Ctrl+C in the studio's terminal must not stop the job
                )  # fmt: skip
            except OSError as e:
                raise JobError(f"cannot start the trainer ({self.python}): {e}", 500) from None
        self._procs[job_id] = proc
        job = _read_json(d / JOB_FILE)
        launches = int(job.get("launches", 0)) + 1
        record = {"spec": asdict(spec), "command": cmd, "pid": proc.pid, "launched": time.time(), "launches": launches}
        atomic_write_text(d / JOB_FILE, json.dumps(record, indent=1))

    # ----------------------------------------------------------------------------------------- curves
    def curves(self, job_id: str, tags: list[str] | None = None, max_points: int = 500) -> dict[str, list]:
        """Scalar histories from the job's tensorboard events: tag -> [[step, value], ...] (downsampled).

        ``tags`` None: every ``train/*`` and ``loss/*`` tag plus ``perf/steps_per_s``. Reads incrementally.
        """
        d = self.run_dir(job_id)
        events = d / "events"
        if not events.is_dir():
            return {}
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

        with self._lock:
            acc = self._curves.get(job_id)
            if acc is None:
                acc = self._curves[job_id] = EventAccumulator(str(events), size_guidance={"scalars": 0})
            acc.Reload()
            available = acc.Tags().get("scalars", [])
            if tags is None:
                wanted = [t for t in available if t.startswith(DEFAULT_CURVE_PREFIXES) or t in DEFAULT_CURVE_TAGS]
            else:
                wanted = [t for t in tags if t in available]
            out = {}
            for t in wanted:
                points = [[int(e.step), float(e.value)] for e in acc.Scalars(t) if math.isfinite(e.value)]
                sampled = points[:: max(1, math.ceil(len(points) / max_points))]
                if sampled and sampled[-1] != points[-1]:
                    sampled.append(points[-1])  # always show the newest value
                out[t] = sampled
        return out
