"""``/api/v1/jobs``: the assessment job of a pass, and retrying a failed one."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, status
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse

from service.api.deps import ERRORS, AdminDep, ReadDep, SessionDep, error
from service.api.fields import JobId
from service.api.schemas import ErrorBody, JobOut
from service.fleet.report import job_out
from service.pipeline import jobs
from service.store.models import AuditEvent, Job

router = APIRouter(prefix="/jobs", tags=["jobs"])


def _get_job(session: SessionDep, job_id: int) -> Job:
    job = session.get(Job, job_id)
    if job is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no job {job_id}")
    return job


@router.get("/{job_id:id}", response_model=JobOut, responses={**ERRORS, 404: {"model": ErrorBody}})
def get_job(_: ReadDep, session: SessionDep, job_id: JobId) -> dict[str, Any]:
    """A job: its status, attempts, lease and, when it failed, its error code and message."""
    return job_out(_get_job(session, job_id))


@router.post(
    "/{job_id:id}/retry",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=JobOut,
    responses={**ERRORS, 404: {"model": ErrorBody}, 409: {"model": ErrorBody}},
)
def retry_job(
    request: Request, principal: AdminDep, session: SessionDep, job_id: JobId
) -> JSONResponse:
    """Queue a failed job again (admin)."""
    job = _get_job(session, job_id)
    try:
        jobs.retry(session, job)
    except ValueError as exc:
        raise error(status.HTTP_409_CONFLICT, "not_failed", str(exc)) from exc
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="job.retry",
            pass_id=job.pass_id,
            detail={"job_id": job.id},
        )
    )
    session.commit()
    worker = getattr(request.app.state, "worker", None)
    if worker is not None:
        worker.notify()
    return JSONResponse(jsonable_encoder(job_out(job)), status_code=status.HTTP_202_ACCEPTED)
