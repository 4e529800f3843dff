"""Stage-3 and pipeline job specs; a pipeline's status summed up from its stages' run folders."""

import json
import time

import pytest

from anybody_studio.server.job_spec import JobError, JobSpec
from anybody_studio.server.jobs import JobManager
from anybody_studio.server.pipeline_status import pipeline_status, stage_dirs


def write_stage(folder, state, iteration=2, total=4, final=False):
    folder.mkdir(parents=True)
    status = {"state": state, "iteration": iteration, "total": total, "updated": time.time(), "steps_per_s": 100.0}
    (folder / "status.json").write_text(json.dumps(status))
    (folder / "checkpoints").mkdir()
    (folder / "checkpoints" / "latest.pt").write_bytes(b"x")
    if final:
        (folder / "final.pt").write_bytes(b"x")


def test_stage3_and_pipeline_specs(tmp_path):
    kp5 = tmp_path / "kp5.pt"
    kp5.write_bytes(b"x")
    args = JobSpec("stage3", "tiny", parent=str(kp5), task="reach").args(tmp_path / "out")
    assert args[args.index("--kp5") + 1] == str(kp5) and args[args.index("--task") + 1] == "reach"
    with pytest.raises(JobError, match="needs its input bundle"):
        JobSpec("stage3", "tiny").validate()
    with pytest.raises(JobError, match="only stage3 takes a task"):
        JobSpec("stage1-teacher", "tiny", task="reach").validate()
    with pytest.raises(JobError, match="preset iteration count"):
        JobSpec("pipeline", "tiny", iterations=3).validate()
    assert JobSpec("pipeline", "tiny").args(tmp_path / "p")[:3] == ["pipeline", "--preset", "tiny"]


def test_pipeline_status_counts_stages_and_reports_the_current_one(tmp_path):
    d = tmp_path / "pipe"
    names = stage_dirs()
    write_stage(d / names[0], "finished", 4, 4, final=True)
    write_stage(d / names[1], "running", 1, 3)
    s = pipeline_status(d)
    assert (s["iteration"], s["total"]) == (1, len(names)) and s["state"] == "running"
    assert s["stage"] == f"pipeline: {names[1]} (1/3)" and s["steps_per_s"] == 100.0 and s["final_bundle"] is None
    assert s["latest_checkpoint"].endswith(f"{names[1]}/checkpoints/latest.pt")


def test_a_finished_pipeline_job_is_listed_finished_with_its_kp5_bundle(tmp_path):
    root = tmp_path / "runs"
    d = root / "pipe"
    for name in stage_dirs():
        write_stage(d / name, "finished", 3, 3, final=True)
    job = {"spec": {"stage": "pipeline", "preset": "tiny"}, "pid": 999999, "launched": time.time() - 60}
    (d / "job.json").write_text(json.dumps(job))
    info = JobManager(root).get("pipe")
    assert info.state == "finished" and info.progress == 1.0 and info.stage == "pipeline"
    assert info.final_bundle == str(d / "kp5" / "final.pt")
