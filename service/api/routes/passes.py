"""``/api/v1/passes``: upload a recorded pass, list passes, the per-train report, the raw file."""

from __future__ import annotations

import logging
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Header, Query, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.encoders import jsonable_encoder
from fastapi.responses import FileResponse, JSONResponse, Response
from sqlalchemy import func, select

from detector.errors import RecordingError
from service.api.csvout import CSV_CONTENT, CSV_TYPE, csv_response, wants_csv
from service.api.deps import (
    ERRORS,
    AdminDep,
    IngestDep,
    LookupDep,
    ReadDep,
    SessionDep,
    SessionsDep,
    SettingsDep,
    error,
)
from service.api.fields import (
    IDENTIFIER_PATTERN,
    Offset,
    PassId,
    Sha256,
    Sha256Path,
    StationId,
    Time,
    next_link,
)
from service.api.schemas import (
    ErrorBody,
    JobOut,
    PassAccepted,
    PassFound,
    PassPage,
    PassReport,
    PassStatus,
    Reassessed,
    ReassessQuery,
)
from service.fleet.report import (
    CachedReport,
    ReportCache,
    StateProbe,
    assessment_history,
    etag_matches,
    etag_of,
    job_out,
    job_url,
    pass_report,
    pass_summary,
    pass_url,
    report_state,
)
from service.pipeline import jobs
from service.pipeline.ingest import IdempotencyMismatch, Outcome, ingest
from service.store import storage
from service.store.models import ASSESSMENT_FIELDS, IDEMPOTENCY_KEY_LENGTH, AuditEvent, Job, Pass

log = logging.getLogger("scalewatch.api")
router = APIRouter(prefix="/passes", tags=["passes"])

MCAP_TYPES = ("application/vnd.mcap", "application/octet-stream", "application/x-mcap")
MEDIA_TYPES = {"mcap": "application/vnd.mcap", "json": "application/json"}

UPLOAD_BODY: dict[str, Any] = {
    "required": True,
    "description": "one recorded pass (docs/recording-format.md), as the raw MCAP file, a "
    "multipart form whose part `file` is the MCAP file (or its JSON form, named *.json), or "
    "the JSON form of the pass",
    "content": {
        "application/vnd.mcap": {"schema": {"type": "string", "format": "binary"}},
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "properties": {"file": {"type": "string", "format": "binary"}},
                "required": ["file"],
            }
        },
        "application/json": {
            "schema": {
                "type": "object",
                "description": "the JSON form of a pass (docs/recording-pass.schema.json)",
            },
            "example": {
                "profile": "scalewatch-pass",
                "version": 1,
                "metadata": {
                    "station_id": "LT-VLN-017",
                    "direction": "increasing",
                    "start_time": "2025-03-01T12:00:00.250000Z",
                    "train_id": None,
                    "consist": None,
                },
                "layout": {
                    "sleeper_spacing_m": 0.6,
                    "sleepers": [1, 2],
                    "calibration": [{"sleeper": 1, "rail": "left", "gain": 1.0, "offset": 0.0}],
                },
                "start_time_ns": "1740830400250000000",
                "channels": [
                    {
                        "sleeper": 1,
                        "rail": "left",
                        "unit": "kN",
                        "sample_rate_hz": 10000.0,
                        "position_m": 0.0,
                        "samples": "AACgQgAAoEI=",
                    }
                ],
                "truth": None,
                "detector": [],
            },
        },
    },
}


def _upload_format(content_type: str, filename: str | None) -> str:
    if content_type.startswith("multipart/form-data"):
        return "json" if (filename or "").lower().endswith(".json") else "mcap"
    return "json" if content_type.startswith("application/json") else "mcap"


def _accepted(outcome: Outcome) -> JSONResponse:
    row, job = outcome.pass_row, outcome.job
    body = PassAccepted(
        id=row.id,
        status=row.status,
        sha256=row.sha256,
        duplicate=outcome.duplicate,
        url=pass_url(row.id),
        job_id=job.id if job else None,
        job_url=job_url(job.id) if job else None,
    )
    return JSONResponse(
        body.model_dump(mode="json"),
        status_code=outcome.status_code,
        headers={"Location": pass_url(row.id)},
    )


@router.post(
    "",
    summary="Upload a recorded pass",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=PassAccepted,
    openapi_extra={"requestBody": UPLOAD_BODY},
    responses={
        **ERRORS,
        200: {"model": PassAccepted, "description": "the same file is already stored"},
        413: {"model": ErrorBody, "description": "the body is larger than the size cap"},
        415: {"model": ErrorBody, "description": "a content type other than the three above"},
        422: {
            "model": ErrorBody,
            "description": "the recording is invalid (the reader's code and reason, see "
            "docs/recording-format.md), or the Idempotency-Key was used for another body",
            "content": {
                "application/json": {
                    "example": {
                        "detail": {
                            "code": "bad_timestamps",
                            "message": "/pad_load/2/right: block 2 leaves a gap of 200.0 samples",
                        }
                    }
                }
            },
        },
    },
)
async def upload_pass(
    request: Request,
    principal: IngestDep,
    settings: SettingsDep,
    sessions: SessionsDep,
    idempotency_key: Annotated[
        str | None,
        Header(
            alias="Idempotency-Key",
            max_length=IDEMPOTENCY_KEY_LENGTH,
            pattern=IDENTIFIER_PATTERN,
            description="a retry with the same key and body gets the first answer again",
        ),
    ] = None,
) -> JSONResponse:
    """Store a recorded pass and queue its assessment.

    The body is streamed to disk while its sha256 is computed, up to the size cap (413). The
    file is read with the detector's reader: an invalid one is 422 with the reader's error
    code and reason, and nothing is stored. The same file again answers 200 with the pass
    already stored. Otherwise the file and the pass are durable before the answer: 202 with
    the pass id, its status and its job.
    """
    metrics = request.app.state.metrics
    cap = principal.max_upload_bytes or settings.max_upload_bytes
    sent_type = request.headers.get("content-type") or "application/vnd.mcap"
    content_type = sent_type.lower()  # for the media type; the boundary keeps its case
    if not content_type.startswith((*MCAP_TYPES, "application/json", "multipart/form-data")):
        metrics.rejected.labels("unsupported_media_type").inc()
        raise error(
            status.HTTP_415_UNSUPPORTED_MEDIA_TYPE,
            "unsupported_media_type",
            f"content type {content_type!r}: send application/vnd.mcap, multipart/form-data "
            "or application/json",
        )
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > cap:
        metrics.rejected.labels("too_large").inc()
        raise error(
            status.HTTP_413_CONTENT_TOO_LARGE,
            "too_large",
            f"the body of {length} bytes is larger than the limit of {cap} bytes",
        )
    try:
        spooled = await storage.spool_body(request.stream(), settings.tmp_dir, cap, sent_type)
    except storage.UploadTooLarge as exc:
        metrics.rejected.labels("too_large").inc()
        raise error(status.HTTP_413_CONTENT_TOO_LARGE, "too_large", str(exc)) from exc
    except storage.BadUpload as exc:
        metrics.rejected.labels("bad_upload").inc()
        raise error(status.HTTP_422_UNPROCESSABLE_CONTENT, "bad_upload", str(exc)) from exc
    raw_format = _upload_format(content_type, spooled.filename)
    remote = request.client.host if request.client else None
    try:
        outcome = await run_in_threadpool(
            ingest, sessions, settings, spooled, raw_format, principal, idempotency_key, remote
        )
    except RecordingError as exc:
        log.info("upload by key %d rejected: %s", principal.key_id, exc.code.value)
        metrics.rejected.labels(exc.code.value).inc()
        raise error(status.HTTP_422_UNPROCESSABLE_CONTENT, exc.code.value, exc.message) from exc
    except IdempotencyMismatch as exc:
        metrics.rejected.labels("idempotency_key_reused").inc()
        raise error(
            status.HTTP_422_UNPROCESSABLE_CONTENT, "idempotency_key_reused", str(exc)
        ) from exc
    metrics.ingested.labels("duplicate" if outcome.duplicate else "accepted").inc()
    worker = getattr(request.app.state, "worker", None)
    if worker is not None and outcome.status_code == 202:
        worker.notify()
    return _accepted(outcome)


@router.get("", summary="List passes", response_model=PassPage, responses=ERRORS)
def list_passes(
    request: Request,
    _: ReadDep,
    session: SessionDep,
    settings: SettingsDep,
    station: Annotated[StationId | None, Query(description="station id")] = None,
    since: Annotated[Time | None, Query(description="recorded at or after (RFC 3339)")] = None,
    until: Annotated[Time | None, Query(description="recorded before (RFC 3339)")] = None,
    status_: Annotated[PassStatus | None, Query(alias="status")] = None,
    sha256: Annotated[Sha256 | None, Query(description="the file's SHA-256 (hex)")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Offset = 0,
) -> dict[str, Any]:
    """Passes, the newest recording first, filtered by station, time range and status."""
    where = []
    if station is not None:
        where.append(Pass.station_id == station)
    for bound, value in (("since", since), ("until", until)):
        if value is not None and value.tzinfo is None:
            raise error(422, "naive_time", f"{bound} needs a time zone (e.g. Z)")
    if since is not None:
        where.append(Pass.recorded_at >= since)
    if until is not None:
        where.append(Pass.recorded_at < until)
    if status_ is not None:
        where.append(Pass.status == status_)
    if sha256 is not None:
        where.append(Pass.sha256 == sha256.lower())
    total = session.scalar(select(func.count()).select_from(Pass).where(*where)) or 0
    rows = session.scalars(
        select(Pass)
        .where(*where)
        .order_by(Pass.recorded_at.desc(), Pass.id.desc())
        .limit(limit)
        .offset(offset)
    ).all()
    next_url = None
    if offset + len(rows) < total:
        next_url = next_link(request, settings.public_url, offset=offset + limit, limit=limit)
    return {
        "items": [pass_summary(r) for r in rows],
        "total": total,
        "limit": limit,
        "offset": offset,
        "next": next_url,
    }


REPORT_CSV = [
    "pass_id",
    "station_id",
    "recorded_at",
    "train_id",
    "position",
    "vehicle_type",
    "wheel_id",
    *(f for f in ASSESSMENT_FIELDS if f not in ("signature", "best_match")),
]


def _report_csv(report: dict[str, Any]) -> Response:
    rows = []
    for vehicle in report["vehicles"]:
        for axle in vehicle["axles"]:
            for wheel in axle["wheels"]:
                rows.append(
                    wheel
                    | {
                        "pass_id": report["id"],
                        "station_id": report["station_id"],
                        "recorded_at": report["recorded_at"],
                        "train_id": report["train_id"],
                        "position": vehicle["position"],
                        "vehicle_type": vehicle["vehicle_type"],
                    }
                )
    return csv_response(rows, REPORT_CSV, f"pass-{report['id']}.csv")


def _get_pass(session: SessionDep, pass_id: int) -> Pass:
    row = session.get(Pass, pass_id)
    if row is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no pass {pass_id}")
    return row


@router.get(
    "/{pass_id:id}",
    summary="The per-train report of a pass",
    response_model=PassReport,
    responses={
        **ERRORS,
        304: {"description": "If-None-Match names the current ETag: the report is unchanged"},
        404: {"model": ErrorBody},
        **CSV_CONTENT,
    },
)
async def get_pass(
    request: Request,
    _: ReadDep,
    pass_id: PassId,
    sort: Annotated[
        Literal["consist", "severity"],
        Query(description="consist: in the order they passed; severity: worst first"),
    ] = "consist",
    history: Annotated[
        bool, Query(description="also every earlier assessment of the pass (reassessments)")
    ] = False,
    if_none_match: Annotated[
        str | None,
        Header(
            alias="If-None-Match",
            description="the ETag of a report already held: 304 while it is still current",
        ),
    ] = None,
) -> Response:
    """The pass, its job, and vehicles → axles → wheels with every assessment field (the
    current assessment: the newest successful job's). ``?history=true`` adds every assessment
    of the pass, newest first. ``Accept: text/csv``: one row per wheel (without the
    signatures). The answer has an ``ETag``; ``If-None-Match`` with it is 304 while the report
    is unchanged."""
    entry = await run_in_threadpool(
        _report_entry, request.app, pass_id, sort, history, wants_csv(request)
    )
    headers = {"ETag": entry.etag, "Vary": "Accept", **dict(entry.headers)}
    if etag_matches(if_none_match, entry.etag):
        return Response(status_code=status.HTTP_304_NOT_MODIFIED, headers=headers)
    return Response(entry.body, media_type=entry.media_type, headers=headers)


def _report_entry(app: Any, pass_id: int, sort: str, history: bool, as_csv: bool) -> CachedReport:
    """The serialised report: the cached one while the pass's state is unchanged (one select of
    :class:`StateProbe`), else built and cached."""
    cache: ReportCache = app.state.report_cache
    probe: StateProbe = app.state.state_probe
    variant = (sort, "csv") if as_csv else (sort, "json", history)
    fingerprint = probe.fingerprint(pass_id)
    if fingerprint is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no pass {pass_id}")
    entry = cache.get(pass_id, variant, fingerprint)
    if entry is not None:
        return entry
    with app.state.engine.connect() as connection:
        state = report_state(connection, pass_id)
        if state is None:
            raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no pass {pass_id}")
        report = pass_report(connection, state, sort)
        if as_csv:
            answer = _report_csv(report)
            body = bytes(answer.body)
            media_type = answer.media_type or CSV_TYPE
            headers = [("Content-Disposition", answer.headers["content-disposition"])]
        else:
            if history:
                report["assessments"] = assessment_history(connection, state)
            body = (
                PassReport.model_validate(report)
                .model_dump_json(exclude=None if history else {"assessments"})
                .encode()
            )
            media_type, headers = "application/json", []
    # Kept only if the state did not change while the report was built: the report is then the
    # one of the state probed first (a state never comes back once it has changed).
    if probe.fingerprint(pass_id) != fingerprint:
        return CachedReport(fingerprint, body, media_type, etag_of(body), tuple(headers))
    return cache.put(pass_id, variant, fingerprint, body, media_type, headers)


@router.get(
    "/{pass_id:id}/raw",
    summary="The original file of a pass",
    response_class=FileResponse,
    responses={
        **ERRORS,
        200: {
            "content": {
                "application/vnd.mcap": {"schema": {"type": "string", "format": "binary"}},
                "application/json": {
                    "schema": {"type": "object", "description": "the JSON form as uploaded"}
                },
            },
            "description": "the bytes as uploaded (ETag: the sha256)",
        },
        404: {"model": ErrorBody},
    },
)
def get_raw(
    _: ReadDep, session: SessionDep, settings: SettingsDep, pass_id: PassId
) -> FileResponse:
    """The bytes exactly as uploaded."""
    row = _get_pass(session, pass_id)
    path = settings.data_dir / row.raw_path
    if not path.is_file():
        raise error(status.HTTP_404_NOT_FOUND, "raw_missing", f"the raw file of pass {pass_id}")
    return FileResponse(
        path,
        media_type=MEDIA_TYPES[row.raw_format],
        filename=f"pass-{row.id}.{storage.EXTENSIONS[row.raw_format]}",
        headers={"ETag": f'"{row.sha256}"'},
    )


@router.api_route(
    "/sha256/{sha256}",
    methods=["GET", "HEAD"],
    summary="Is this file stored?",
    response_model=PassFound,
    responses={**ERRORS, 404: {"model": ErrorBody}},
)
def find_by_sha256(_: LookupDep, session: SessionDep, sha256: Sha256Path) -> dict[str, Any]:
    """The pass stored from the file of this SHA-256 (hex), or 404: what ``scalewatch upload``
    asks before it sends a file (a ``read`` or an ``ingest`` key)."""
    row = session.scalars(select(Pass).where(Pass.sha256 == sha256.lower())).first()
    if row is None:
        raise error(status.HTTP_404_NOT_FOUND, "not_found", f"no pass with sha256 {sha256}")
    return {"id": row.id, "status": row.status, "sha256": row.sha256, "url": pass_url(row.id)}


def _pending(session: SessionDep, pass_id: int) -> bool:
    return (
        session.scalar(
            select(Job.id)
            .where(Job.pass_id == pass_id, Job.status.in_(("queued", "running")))
            .limit(1)
        )
        is not None
    )


def _wake(request: Request) -> None:
    worker = getattr(request.app.state, "worker", None)
    if worker is not None:
        worker.notify()


@router.post(
    "/{pass_id:id}/reassess",
    summary="Assess a pass again",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=JobOut,
    responses={**ERRORS, 404: {"model": ErrorBody}, 409: {"model": ErrorBody}},
)
def reassess_pass(
    request: Request,
    principal: AdminDep,
    session: SessionDep,
    settings: SettingsDep,
    pass_id: PassId,
) -> JSONResponse:
    """Queue a new assessment of the pass under the current library and policy (admin). The
    earlier assessments are kept (``GET /passes/{id}?history=true``); the report shows the
    newest once it is done. 409 ``already_queued`` while a job of the pass waits or runs."""
    row = _get_pass(session, pass_id)
    if _pending(session, row.id):
        raise error(
            status.HTTP_409_CONFLICT,
            "already_queued",
            f"pass {pass_id} has a job queued or running",
        )
    job = jobs.enqueue(session, row.id, max_attempts=settings.job_max_attempts, kind="reassess")
    session.flush()
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="pass.reassess",
            pass_id=row.id,
            detail={"job_id": job.id},
        )
    )
    session.commit()
    _wake(request)
    return JSONResponse(jsonable_encoder(job_out(job)), status_code=status.HTTP_202_ACCEPTED)


@router.post(
    "/reassess",
    summary="Assess many passes again",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=Reassessed,
    responses={**ERRORS, 422: {"model": ErrorBody}},
)
def reassess_passes(
    request: Request,
    principal: AdminDep,
    session: SessionDep,
    settings: SettingsDep,
    body: ReassessQuery,
) -> JSONResponse:
    """Queue a new assessment of every stored pass of a station and/or a time range (admin);
    passes with a job already queued or running are skipped."""
    if body.station is None and body.since is None and body.until is None:
        raise error(422, "no_selection", "give station, since or until (or all three)")
    for bound in (body.since, body.until):
        if bound is not None and bound.tzinfo is None:
            raise error(422, "naive_time", "since and until need a time zone (e.g. Z)")
    where: list[Any] = [Pass.status.in_(("processed", "failed"))]
    if body.station is not None:
        where.append(Pass.station_id == body.station)
    if body.since is not None:
        where.append(Pass.recorded_at >= body.since)
    if body.until is not None:
        where.append(Pass.recorded_at < body.until)
    busy = select(Job.pass_id).where(Job.status.in_(("queued", "running")))
    ids = session.scalars(
        select(Pass.id).where(*where, Pass.id.not_in(busy)).order_by(Pass.recorded_at)
    ).all()
    skipped = session.scalar(select(func.count()).select_from(Pass).where(*where)) or 0
    job_ids = []
    for pass_id in ids:
        job = jobs.enqueue(
            session, pass_id, max_attempts=settings.job_max_attempts, kind="reassess"
        )
        session.flush()
        job_ids.append(job.id)
    session.add(
        AuditEvent(
            api_key_id=principal.key_id,
            role=principal.role,
            action="pass.reassess_many",
            detail=body.model_dump(mode="json") | {"queued": len(job_ids)},
        )
    )
    session.commit()
    _wake(request)
    answer = {"queued": len(job_ids), "skipped": int(skipped) - len(job_ids), "job_ids": job_ids}
    return JSONResponse(answer, status_code=status.HTTP_202_ACCEPTED)
