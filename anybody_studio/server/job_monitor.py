"""Training jobs for the studio: a background poller over the :class:`~anybody_studio.server.jobs.JobManager`
and the handlers of the job commands (no viser).

The poller reads the run folders every ``period`` seconds (never on the live loop): the job list, the curves
of the job the panel shows, and state changes, which become notifications (a finished job's bundle can then
be hot-swapped; a failed one shows its log tail). Start/stop/resume run on the poller's worker thread, so
spawning a trainer process never stalls a tick. Everything lives in the run folders, so the list survives a
closed tab and a restarted studio.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import ThreadPoolExecutor

from anybody_studio.server import commands as C
from anybody_studio.server.job_spec import JobError, JobInfo
from anybody_studio.server.jobs import JobManager

log = logging.getLogger("anybody_studio.studio")


class JobMonitor:
    def __init__(self, manager: JobManager, queue: C.CommandQueue, period: float = 1.0):
        self.manager = manager
        self.queue = queue
        self.period = float(period)
        self.jobs: list[JobInfo] = []
        """The latest listing, newest first (replaced as a whole: safe to read from any thread)."""
        self.selected: str | None = None
        """The job whose curves are read (set by the panel)."""
        self.curves: tuple[str | None, dict] = (None, {})
        """``(job id, {tag: [[step, value], ...]})`` of the selected job."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="jobs")
        self.poll()

    def register(self, session) -> None:
        """Handle the job commands (on the main loop: they only hand the work to the worker)."""
        m = self.manager
        session.register(C.StartJob, lambda c: self._submit("start", lambda: m.start(c.spec), announce=True))
        session.register(C.StopJob, lambda c: self._submit("stop", lambda: m.stop(c.job_id, c.force)))
        session.register(C.ResumeJob, lambda c: self._submit("resume", lambda: m.resume(c.job_id), announce=True))
        session.register(C.SwapJobBundle, lambda c: self._submit("swap", lambda: self._swap(c.job_id)))

    # ------------------------------------------------------------------------------------------ polling
    def poll(self) -> None:
        """One read of the run folders (poller thread; also once at start)."""
        try:
            self.jobs = self.manager.list()
            for job in self.manager.changes():
                self._announce(job)
            selected = self.selected
            if selected is not None:
                self.curves = (selected, self.manager.curves(selected))
        except (JobError, OSError, ValueError) as e:
            log.warning("reading the jobs failed: %s", e)
        except Exception:  # tensorboard or a half-written folder must not kill the poller
            log.exception("reading the jobs failed")

    def _announce(self, job: JobInfo) -> None:
        if job.state == "finished":
            hint = "; swap it in from Jobs" if job.final_bundle else ""
            self._notify("Job finished", f"{job.id} reached iteration {job.iteration}{hint}")
        elif job.state == "failed":
            last = job.log_tail.strip().splitlines()[-1:] or [""]
            self._notify("Job failed", f"{job.id}: {job.error or 'see its log'} {last[0][:200]}", "error")
        elif job.state == "stopped":
            self._notify("Job stopped", f"{job.id} at iteration {job.iteration}")

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            self.poll()

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="job-monitor", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._pool.shutdown(wait=False, cancel_futures=True)

    def get(self, job_id: str | None) -> JobInfo | None:
        return next((j for j in self.jobs if j.id == job_id), None)

    # ------------------------------------------------------------------------------------------ actions
    def _swap(self, job_id: str) -> None:
        info = self.manager.get(job_id)
        if info.final_bundle is None:
            raise JobError(f"job {job_id!r} has no final bundle yet ({info.state})", 409)
        self.queue.put(C.LoadBundle(info.final_bundle, f"{job_id}/final.pt", origin="jobs"))

    def _submit(self, what: str, fn, announce: bool = False) -> None:
        def run() -> None:
            try:
                info = fn()
            except JobError as e:
                self._notify(f"Cannot {what} the job", str(e), "error")
                return
            except Exception as e:  # noqa: BLE001 - reported, the studio keeps running
                log.exception("job %s failed", what)
                self._notify(f"Cannot {what} the job", f"{type(e).__name__}: {e}", "error")
                return
            if announce and isinstance(info, JobInfo):
                self.selected = info.id
                self._notify("Job started", f"{info.id}: {info.stage}, preset {info.preset}")
            self.poll()

        self._pool.submit(run)

    def _notify(self, title: str, body: str, level: str = "info") -> None:
        self.queue.put(C.Notify(title, body, level, origin="jobs"))
