"""``/api/jobs``: start, list, get (with curves and log), stop and resume training jobs."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Query, Request
from pydantic import BaseModel, Field

from anybody_studio.motion.errors import MotionError
from anybody_studio.server.api.deps import service
from anybody_studio.server.job_spec import JobError, JobSpec

router = APIRouter(prefix="/api/jobs", tags=["jobs"])


class StartJob(BaseModel):
    stage: str = Field(description="stage1-teacher, stage1-distill, stage2, stage3 or pipeline.")
    preset: str = Field("cpu", description="paper, cpu or tiny.")
    motions: list[str] = Field(default_factory=list, description="Motion names in the library (empty: shipped corpus).")
    name: str | None = Field(None, description="Run folder name (default: <stage>-<date>-<time>).")
    iterations: int | None = Field(None, ge=1)
    num_envs: int | None = Field(None, ge=1)
    seed: int = 0
    device: str = "cpu"
    parent_job: str | None = Field(None, description="The finished job whose final bundle this stage starts from.")
    task: str | None = Field(None, description="stage3's task: locomotion, writing or reach.")


class StopJob(BaseModel):
    force: bool = Field(False, description="SIGKILL instead of SIGTERM (no final checkpoint).")


class ResumeJob(BaseModel):
    iterations: int | None = Field(None, ge=1, description="A new total (needed to continue a finished job).")


def _call(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except JobError as e:
        raise HTTPException(e.code, str(e)) from None


@router.get("", summary="All jobs under the runs folder, newest first")
def list_jobs(request: Request) -> dict:
    return {"jobs": [j.to_dict() for j in service(request, "jobs").list()]}


@router.post("", status_code=201, summary="Start a training job")
def start_job(request: Request, body: StartJob) -> dict:
    jobs = service(request, "jobs")
    motions = []
    if body.motions:
        lib = service(request, "motions")
        for name in body.motions:
            try:
                motions.append(str(lib.resolve(name)))
            except MotionError as e:
                raise HTTPException(404 if "no motion" in str(e) else 400, str(e)) from None
    parent = None
    if body.parent_job is not None:
        info = _call(jobs.get, body.parent_job)
        if info.final_bundle is None:
            raise HTTPException(409, f"job {body.parent_job!r} has no final bundle ({info.state})")
        parent = info.final_bundle
    spec = JobSpec(
        body.stage, body.preset, tuple(motions), body.name or "", body.iterations, body.num_envs, body.seed,
        body.device, parent, body.task or "",
    )  # fmt: skip
    return _call(jobs.start, spec).to_dict()


@router.get("/{job_id:path}/curves", summary="Training curves (tensorboard scalars) of a job")
def job_curves(request: Request, job_id: str, tag: list[str] | None = Query(None), max_points: int = 500) -> dict:
    jobs = service(request, "jobs")
    _call(jobs.get, job_id)
    return {"curves": _call(jobs.curves, job_id, tag, max(2, min(max_points, 5000)))}


@router.get("/{job_id:path}/log", summary="The end of a job's log")
def job_log(request: Request, job_id: str, lines: int = 100) -> dict:
    jobs = service(request, "jobs")
    _call(jobs.get, job_id)
    return {"log": _call(jobs.log_tail, job_id, max(1, min(lines, 2000)))}


@router.post("/{job_id:path}/stop", summary="Stop a job (it checkpoints and marks itself stopped)")
def stop_job(request: Request, job_id: str, body: StopJob | None = None) -> dict:
    return _call(service(request, "jobs").stop, job_id, force=bool(body and body.force)).to_dict()


@router.post("/{job_id:path}/resume", summary="Resume a stopped or failed job from its latest checkpoint")
def resume_job(request: Request, job_id: str, body: ResumeJob | None = None) -> dict:
    return _call(service(request, "jobs").resume, job_id, body.iterations if body else None).to_dict()


@router.get("/{job_id:path}", summary="One job's state and progress")
def get_job(request: Request, job_id: str) -> dict:
    return _call(service(request, "jobs").get, job_id).to_dict()
