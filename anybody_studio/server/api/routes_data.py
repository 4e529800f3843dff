"""``/api/keypoints`` (keypoint trajectory files) and ``/api/policies`` (list, current, hot-swap)."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request
from fastapi.responses import Response
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from anybody_studio.server.api.deps import parse_json, read_limited, service
from anybody_studio.server.api.services import find_policy_by_path
from anybody_studio.server.api.stores import StoreError
from anybody_studio.server.job_spec import JobError

router = APIRouter(prefix="/api")


def _store_call(fn, *args):
    try:
        return fn(*args)
    except StoreError as e:
        raise HTTPException(e.code, str(e)) from None


# ------------------------------------------------------------------------------------------- keypoints
@router.get("/keypoints", tags=["keypoints"], summary="Keypoint trajectory files")
def list_keypoints(request: Request) -> dict:
    return {"trajectories": service(request, "keypoints").names()}


@router.get("/keypoints/{name}", tags=["keypoints"], summary="A keypoint trajectory as its JSON document")
def get_keypoints(request: Request, name: str) -> dict:
    return _store_call(service(request, "keypoints").get, name)


@router.put(
    "/keypoints/{name}",
    tags=["keypoints"],
    summary="Write a keypoint trajectory (JSON document, validated; authored files keep their keyframes)",
    openapi_extra={"requestBody": {"content": {"application/json": {"schema": {"type": "object"}}}}},
)
async def put_keypoints(request: Request, name: str) -> dict:
    store = service(request, "keypoints")
    body = await read_limited(request, request.app.state.config.max_upload_bytes, "the keypoint document")
    doc = parse_json(body, "the keypoint document")
    traj = await run_in_threadpool(_store_call, store.put, name, doc)
    return {"name": name, "keypoints": list(traj.names), "samples": traj.num_frames, "duration_s": traj.duration}


@router.delete("/keypoints/{name}", tags=["keypoints"], status_code=204, summary="Delete a keypoint trajectory")
def delete_keypoints(request: Request, name: str) -> Response:
    _store_call(service(request, "keypoints").delete, name)
    return Response(status_code=204)


# -------------------------------------------------------------------------------------------- policies
class SwapRequest(BaseModel):
    name: str | None = Field(None, description="A policy name from GET /api/policies.")
    job: str | None = Field(None, description="Or a finished job id: its final bundle is swapped in.")


@router.get("/policies", tags=["policies"], summary="Policy bundles that can be swapped in")
def list_policies(request: Request) -> dict:
    return {"policies": service(request, "policies").list()}


@router.get("/policies/current", tags=["policies"], summary="The policy running in the live rollout")
def current_policy(request: Request) -> dict:
    return service(request, "policies").current()


@router.post("/policies/swap", tags=["policies"], status_code=202, summary="Hot-swap a policy between two ticks")
def swap_policy(request: Request, body: SwapRequest) -> dict:
    policies = service(request, "policies")
    if (body.name is None) == (body.job is None):
        raise HTTPException(400, "give either a policy name or a job id")
    name = body.name
    if body.job is not None:
        try:
            info = service(request, "jobs").get(body.job)
        except JobError as e:
            raise HTTPException(e.code, str(e)) from None
        if info.final_bundle is None:
            raise HTTPException(409, f"job {body.job!r} has no final bundle ({info.state})")
        name = find_policy_by_path(policies, info.final_bundle)
        if name is None:
            raise HTTPException(404, f"{info.final_bundle} is not among the policies this studio offers")
    try:
        return policies.swap(name)
    except KeyError as e:
        raise HTTPException(404, str(e).strip("'\"")) from None
