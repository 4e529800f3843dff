"""The job manager: real `tiny` trainer processes to the end, killed, resumed, stopped; runs found again."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from anybody_studio.server.job_spec import JobError, JobSpec
from anybody_studio.server.jobs import JobManager, pid_alive


def wait_for(predicate, timeout=180.0, period=0.2):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    raise AssertionError("timed out")


def ended(jobs, job_id, timeout=180.0):
    """The job's info once its process has ended."""
    return wait_for(lambda: (lambda j: None if j.alive else j)(jobs.get(job_id)), timeout)


def reaches(jobs, job_id, check, timeout=180.0):
    """The job's info once ``check(info)`` holds."""
    return wait_for(lambda: (lambda j: j if check(j) else None)(jobs.get(job_id)), timeout)


def test_a_tiny_job_runs_to_the_end_and_is_found_again(tmp_path, tiny_motions):
    jobs = JobManager(tmp_path / "runs")
    assert jobs.changes() == []
    info = jobs.start(JobSpec("stage1-teacher", "tiny", (str(tiny_motions),), name="teacher"))
    assert info.state in ("starting", "running") and info.alive and info.managed
    done = ended(jobs, "teacher")
    assert done.state == "finished", done.log_tail
    assert done.iteration == done.total == 3 and done.progress == 1.0 and done.error is None
    assert done.final_bundle.endswith("final.pt") and os.path.isfile(done.final_bundle)
    assert done.steps_per_s > 0 and "reward" in done.metrics and not done.can_resume
    assert "finished at iteration 3" in jobs.log_tail("teacher")
    curves = jobs.curves("teacher")
    assert [step for step, _ in curves["train/reward"]] == [1, 2, 3]
    assert "loss/surrogate" in curves and "perf/steps_per_s" in curves
    assert set(jobs.curves("teacher", ["train/reward", "nope"])) == {"train/reward"}
    assert [j.state for j in jobs.changes()] == ["finished"]
    assert jobs.changes() == []
    # a restarted studio: a new manager over the same folder
    again = JobManager(tmp_path / "runs").get("teacher")
    assert again.state == "finished" and again.final_bundle == done.final_bundle
    with pytest.raises(JobError, match="exists already") as e:
        jobs.start(JobSpec("stage1-teacher", "tiny", (str(tiny_motions),), name="teacher"))
    assert e.value.code == 409
    with pytest.raises(JobError, match="more iterations"):
        jobs.resume("teacher")


def test_a_killed_job_is_failed_with_its_log_then_resumes_and_stops_cleanly(tmp_path, tiny_motions):
    jobs = JobManager(tmp_path / "runs", max_running=1)
    spec = JobSpec("stage1-teacher", "tiny", (str(tiny_motions),), name="long", iterations=100_000)
    jobs.start(spec)
    with pytest.raises(JobError, match="at most 1") as e:
        jobs.start(JobSpec("stage1-teacher", "tiny", (str(tiny_motions),), name="second"))
    assert e.value.code == 409
    running = reaches(jobs, "long", lambda j: j.state == "running" and j.latest_checkpoint)
    assert running.total == 100_000 and running.eta_s is not None and running.can_stop
    os.kill(running.pid, signal.SIGKILL)  # a crash: no final state written
    failed = ended(jobs, "long", timeout=30)
    assert failed.state == "failed" and "without a final state" in failed.error and "-9" in failed.error
    assert "[stage1-teacher] it" in failed.log_tail and failed.can_resume
    with pytest.raises(JobError, match="not running"):
        jobs.stop("long")
    # a new studio finds the dead job failed too (the pid is gone)
    assert JobManager(tmp_path / "runs").get("long").state == "failed"

    resumed = jobs.resume("long")
    assert resumed.alive and resumed.state in ("starting", "running")
    wait_for(lambda: "resumed from" in jobs.log_tail("long"))
    back = reaches(jobs, "long", lambda j: j.state == "running")
    stopping = jobs.stop(back.id)
    assert stopping.pid == back.pid
    stopped = ended(jobs, "long", timeout=60)
    assert stopped.state == "stopped", stopped.log_tail
    assert stopped.latest_checkpoint and stopped.final_bundle is None and stopped.can_resume
    assert json.loads((tmp_path / "runs" / "long" / "job.json").read_text())["launches"] == 2


def test_specs_are_checked_before_anything_runs(tmp_path, tiny_motions):
    jobs = JobManager(tmp_path / "runs")
    m = (str(tiny_motions),)
    for spec, message in (
        (JobSpec("stage9", "tiny", m), "unknown stage"),
        (JobSpec("stage1-teacher", "huge", m), "unknown preset"),
        (JobSpec("stage1-teacher", "tiny", m, name="../evil"), "job name"),
        (JobSpec("stage1-teacher", "tiny", m, name=".hidden"), "job name"),
        (JobSpec("stage1-teacher", "tiny", (str(tmp_path / "missing"),)), "do not exist"),
        (JobSpec("stage1-distill", "tiny", m), "input bundle"),
        (JobSpec("stage2", "tiny", m, parent=str(tmp_path / "no.pt")), "does not exist"),
        (JobSpec("stage1-teacher", "tiny", m, iterations=0), "positive integer"),
        (JobSpec("stage1-teacher", "tiny", m, device="tpu"), "unknown device"),
    ):
        with pytest.raises(JobError, match=message):
            jobs.start(spec)
    assert not (tmp_path / "runs").exists() or not any((tmp_path / "runs").iterdir())
    for bad in ("../x", "/etc", "a/../../b", ".git", ""):
        with pytest.raises(JobError, match="bad job id"):
            jobs.run_dir(bad)
    with pytest.raises(JobError, match="no job") as e:
        jobs.get("nothing")
    assert e.value.code == 404


def test_terminal_runs_are_listed_and_a_dead_running_one_is_failed(tmp_path):
    root = tmp_path / "runs"
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert not pid_alive(dead.pid) and not pid_alive(os.getpid(), marker="no-such-marker")
    (root / "crashed").mkdir(parents=True)
    (root / "crashed" / "status.json").write_text(
        json.dumps({"stage": "stage2", "state": "running", "iteration": 5, "total": 10, "pid": dead.pid})
    )
    (root / "group" / "done" / "checkpoints").mkdir(parents=True)
    (root / "group" / "done" / "final.pt").write_bytes(b"x")
    (root / "group" / "done" / "status.json").write_text(
        json.dumps({"stage": "stage1-teacher", "state": "finished", "iteration": 3, "total": 3, "started": 1.0})
    )
    (root / "notarun").mkdir()
    jobs = {j.id: j for j in JobManager(root).list()}
    assert set(jobs) == {"crashed", "group/done"}
    assert jobs["crashed"].state == "failed" and jobs["crashed"].progress == 0.5 and not jobs["crashed"].managed
    assert jobs["group/done"].state == "finished" and jobs["group/done"].final_bundle.endswith("final.pt")
