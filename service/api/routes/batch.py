"""``POST /api/v1/passes/batch`` (many files at once) and ``POST /api/v1/assess`` (nothing stored).

A batch is a multipart form of many files, or one tar (optionally gzip, bzip2 or xz) or zip
archive. Each file goes through the same ingestion as a single upload and gets its own result;
one bad file never loses the good ones. Archive entries with an absolute path or ``..``, and
entries that are not regular files (links, devices), are refused (``unsafe_path``,
``not_a_file``) and never extracted; directories are skipped.

An archive is bounded before anything is stored: an entry whose declared size is over the body
cap is refused (``too_large``) without being extracted, and the files of the archive together
may hold at most ``max_batch_bytes`` uncompressed. A zip's central directory gives every size
up front, so a zip that declares more is refused at once; a tar.gz by its gzip trailer, and any
tar header by header;
and the bytes actually extracted are counted too (declared sizes can lie). Past the total the
whole request is ``archive_too_large`` (413) and nothing of it is kept: every entry is
extracted to a temporary file first, and ingested only once the archive is known to fit.
"""

from __future__ import annotations

import logging
import tarfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse

from detector.errors import RecordingError
from detector.records import VehicleType
from service.api.deps import ERRORS, IngestDep, SessionsDep, SettingsDep, error
from service.api.schemas import AssessOut, BatchResult, ErrorBody
from service.fleet.report import pass_url
from service.pipeline.assessor import AssessmentFailed, assess
from service.pipeline.ingest import Principal, ingest, validate
from service.settings import Settings
from service.store import storage

log = logging.getLogger("scalewatch.api")
router = APIRouter(tags=["integrators"])

TAR_TYPES = (
    "application/x-tar",
    "application/tar",
    "application/gzip",
    "application/x-gzip",
    "application/x-gtar",
    "application/x-bzip2",
    "application/x-xz",
)
ZIP_TYPES = ("application/zip", "application/x-zip-compressed")
MAX_ENTRIES = 10_000
RECORDING_SUFFIXES = (".mcap", ".json")


def _format(name: str) -> str:
    return "json" if name.lower().endswith(".json") else "mcap"


def _refused(name: str, code: str, message: str, http: int = 422) -> dict[str, Any]:
    return {
        "name": name,
        "status": http,
        "code": code,
        "message": message,
        "id": None,
        "sha256": None,
        "duplicate": False,
        "url": None,
    }


def _ingest_one(
    request: Request,
    sessions: Any,
    settings: Settings,
    principal: Principal,
    spooled: storage.Spooled,
) -> dict[str, Any]:
    name = spooled.filename or "file"
    metrics = request.app.state.metrics
    remote = request.client.host if request.client else None
    try:
        outcome = ingest(sessions, settings, spooled, _format(name), principal, None, remote)
    except RecordingError as exc:
        metrics.rejected.labels(exc.code.value).inc()
        return _refused(name, exc.code.value, exc.message)
    metrics.ingested.labels("duplicate" if outcome.duplicate else "accepted").inc()
    row = outcome.pass_row
    return {
        "name": name,
        "status": outcome.status_code,
        "code": None,
        "message": None,
        "id": row.id,
        "sha256": row.sha256,
        "duplicate": outcome.duplicate,
        "url": pass_url(row.id),
    }


class ArchiveTooLarge(Exception):
    """The files of an archive hold more, uncompressed, than ``max_batch_bytes``."""


def _entry_too_large(name: str, size: int, cap: int) -> tuple[str, str, int]:
    return ("too_large", f"{name!r}: {size} bytes, more than the limit of {cap} bytes", 413)


def _declared_total(kind: str, declared: int, total_cap: int) -> None:
    if declared > total_cap:
        raise ArchiveTooLarge(
            f"the files of the {kind} archive hold more than {total_cap} bytes uncompressed "
            f"({declared} bytes declared so far), the limit of a batch"
        )


def _gzip_size(path: Path) -> int | None:
    """What a gzip file's trailer says it holds uncompressed (ISIZE: the last member's size
    modulo 4 GiB, so never more than the truth), or None if it is not gzip."""
    with path.open("rb") as stream:
        if stream.read(2) != b"\x1f\x8b" or stream.seek(0, 2) < 20:
            return None
        stream.seek(-4, 2)
        return int.from_bytes(stream.read(4), "little")


TAR_OVERHEAD = 1024 * (MAX_ENTRIES + 1) + 20 * 1024
"""Most bytes a tar of MAX_ENTRIES files holds besides the files (headers, padding, end)."""


def _tar_members(path: Path, cap: int, total_cap: int) -> Iterator[tuple[str, Any]]:
    isize = _gzip_size(path)
    if isize is not None:  # a gzip bomb made honestly is refused without being inflated
        _declared_total("tar", isize - TAR_OVERHEAD, total_cap)
    declared = 0
    with tarfile.open(path, mode="r:*") as archive:
        for count, member in enumerate(archive):
            if count >= MAX_ENTRIES:
                yield member.name, ("too_many_files", f"more than {MAX_ENTRIES} entries")
                return
            if member.isdir():
                continue
            if member.isfile():
                declared += member.size
                _declared_total("tar", declared, total_cap)
            try:
                storage.safe_entry_name(member.name)
            except storage.UnsafeEntry as exc:
                yield member.name, ("unsafe_path", str(exc))
                continue
            if not member.isfile():
                yield member.name, ("not_a_file", f"{member.name!r}: not a regular file")
                continue
            if member.size > cap:
                yield member.name, _entry_too_large(member.name, member.size, cap)
                continue
            source = archive.extractfile(member)
            if source is None:
                yield member.name, ("not_a_file", f"{member.name!r}: not a regular file")
                continue
            yield member.name, source


def _zip_members(path: Path, cap: int, total_cap: int) -> Iterator[tuple[str, Any]]:
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
        _declared_total(
            "zip", sum(i.file_size for i in infos[: MAX_ENTRIES + 1] if not i.is_dir()), total_cap
        )
        for count, info in enumerate(infos):
            if count >= MAX_ENTRIES:
                yield info.filename, ("too_many_files", f"more than {MAX_ENTRIES} entries")
                return
            if info.is_dir():
                continue
            try:
                storage.safe_entry_name(info.filename)
            except storage.UnsafeEntry as exc:
                yield info.filename, ("unsafe_path", str(exc))
                continue
            if (info.external_attr >> 16) & 0o170000 == 0o120000:
                yield info.filename, ("not_a_file", f"{info.filename!r}: a symbolic link")
                continue
            if info.file_size > cap:
                yield info.filename, _entry_too_large(info.filename, info.file_size, cap)
                continue
            with archive.open(info) as source:
                yield info.filename, source


def _extract(
    members: Iterator[tuple[str, Any]], tmp_dir: Path, cap: int, total_cap: int, kind: str
) -> list[tuple[str, storage.Spooled | tuple[Any, ...]]]:
    """Every entry to its own temporary file (or why not), at most ``total_cap`` bytes in all
    (:class:`ArchiveTooLarge`: nothing is kept then)."""
    entries: list[tuple[str, storage.Spooled | tuple[Any, ...]]] = []
    used = 0
    try:
        for name, source in members:
            if isinstance(source, tuple):
                entries.append((name, source))
                continue
            room = total_cap - used
            try:
                spooled = storage.spool_stream(source, tmp_dir, min(cap, room), name)
            except storage.UploadTooLarge as exc:
                if room < cap:
                    raise ArchiveTooLarge(
                        f"the files of the {kind} archive hold more than {total_cap} bytes "
                        "uncompressed, the limit of a batch (more than their headers declare)"
                    ) from exc
                used += cap
                entries.append((name, ("too_large", str(exc), 413)))
                continue
            except (OSError, EOFError, zipfile.BadZipFile, tarfile.TarError) as exc:
                entries.append((name, ("bad_archive", f"{type(exc).__name__}: {exc}")))
                continue
            used += spooled.size
            entries.append((name, spooled))
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError) as exc:
        if not entries:
            raise error(
                status.HTTP_422_UNPROCESSABLE_CONTENT,
                "bad_archive",
                f"the {kind} archive cannot be read: {type(exc).__name__}: {exc}",
            ) from exc
        entries.append(("(archive)", ("bad_archive", f"{type(exc).__name__}: {exc}")))
    except BaseException:
        _discard(entries)
        raise
    return entries


def _discard(entries: list[tuple[str, storage.Spooled | tuple[Any, ...]]]) -> None:
    for _, item in entries:
        if isinstance(item, storage.Spooled):
            item.discard()


def _archive_batch(
    request: Request,
    sessions: Any,
    settings: Settings,
    principal: Principal,
    archive: storage.Spooled,
    kind: str,
    cap: int,
) -> list[dict[str, Any]]:
    members = _zip_members if kind == "zip" else _tar_members
    total_cap = settings.max_batch_bytes
    try:
        entries = _extract(
            members(archive.path, cap, total_cap), settings.tmp_dir, cap, total_cap, kind
        )
    except ArchiveTooLarge as exc:
        request.app.state.metrics.rejected.labels("archive_too_large").inc()
        raise error(status.HTTP_413_CONTENT_TOO_LARGE, "archive_too_large", str(exc)) from exc
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError) as exc:
        raise error(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            "bad_archive",
            f"the {kind} archive cannot be read: {type(exc).__name__}: {exc}",
        ) from exc
    results = []
    entries.reverse()  # taken from the end, in the archive's order
    try:
        while entries:
            name, item = entries.pop()
            if isinstance(item, storage.Spooled):
                results.append(_ingest_one(request, sessions, settings, principal, item))
            else:
                results.append(_refused(name, *item))
    finally:
        _discard(entries)
    return results


@router.post(
    "/passes/batch",
    summary="Upload many passes",
    response_model=BatchResult,
    openapi_extra={
        "requestBody": {
            "required": True,
            "description": "a multipart form of files (any field name; a file named *.json is "
            "the JSON form), or one tar (.tar, .tar.gz, …) or zip archive of recordings",
            "content": {
                "multipart/form-data": {
                    "schema": {
                        "type": "object",
                        "properties": {
                            "files": {
                                "type": "array",
                                "items": {"type": "string", "format": "binary"},
                            }
                        },
                    }
                },
                "application/x-tar": {"schema": {"type": "string", "format": "binary"}},
                "application/gzip": {"schema": {"type": "string", "format": "binary"}},
                "application/zip": {"schema": {"type": "string", "format": "binary"}},
            },
        }
    },
    responses={
        **ERRORS,
        413: {
            "model": ErrorBody,
            "description": "the whole body is larger than the cap (too_large), or the files "
            "of an archive are, uncompressed, larger than max_batch_bytes (archive_too_large)",
        },
        415: {"model": ErrorBody},
        422: {"model": ErrorBody, "description": "an archive that cannot be read at all"},
    },
)
async def upload_batch(
    request: Request,
    principal: IngestDep,
    settings: SettingsDep,
    sessions: SessionsDep,
) -> JSONResponse:
    """Store many recorded passes: a result per file (as a single upload would answer it),
    in the order of the form or the archive. 200 even when some files were refused."""
    metrics = request.app.state.metrics
    cap = principal.max_upload_bytes or settings.max_upload_bytes
    sent_type = request.headers.get("content-type") or ""
    content_type = sent_type.lower()
    length = request.headers.get("content-length")
    if length is not None and length.isdigit() and int(length) > cap:
        metrics.rejected.labels("too_large").inc()
        raise error(413, "too_large", f"the body of {length} bytes is larger than {cap} bytes")
    try:
        if content_type.startswith("multipart/form-data"):
            parts = await storage.spool_parts(request.stream(), settings.tmp_dir, cap, sent_type)
            results = []
            for spooled in parts:
                results.append(
                    await run_in_threadpool(
                        _ingest_one, request, sessions, settings, principal, spooled
                    )
                )
        elif content_type.startswith(TAR_TYPES + ZIP_TYPES):
            kind = "zip" if content_type.startswith(ZIP_TYPES) else "tar"
            archive = await storage.spool_body(
                request.stream(), settings.tmp_dir, cap, "application/octet-stream"
            )
            try:
                results = await run_in_threadpool(
                    _archive_batch, request, sessions, settings, principal, archive, kind, cap
                )
            finally:
                archive.discard()
        else:
            metrics.rejected.labels("unsupported_media_type").inc()
            raise error(
                415,
                "unsupported_media_type",
                f"content type {content_type!r}: send multipart/form-data, a tar or a zip",
            )
    except storage.UploadTooLarge as exc:
        metrics.rejected.labels("too_large").inc()
        raise error(413, "too_large", str(exc)) from exc
    except storage.BadUpload as exc:
        raise error(422, "bad_upload", str(exc)) from exc
    worker = getattr(request.app.state, "worker", None)
    if worker is not None and any(r["status"] == 202 for r in results):
        worker.notify()
    body = {
        "files": len(results),
        "accepted": sum(1 for r in results if r["status"] == 202),
        "duplicates": sum(1 for r in results if r["duplicate"]),
        "rejected": sum(1 for r in results if r["status"] >= 400),
        "results": results,
    }
    return JSONResponse(body)


@router.post(
    "/assess",
    summary="Assess a pass without storing it",
    response_model=AssessOut,
    openapi_extra={
        "requestBody": {
            "required": True,
            "description": "the JSON form of a pass (docs/recording-format.md), or the MCAP file",
            "content": {
                "application/json": {"schema": {"type": "object"}},
                "application/vnd.mcap": {"schema": {"type": "string", "format": "binary"}},
            },
        }
    },
    responses={
        **ERRORS,
        413: {"model": ErrorBody},
        422: {"model": ErrorBody, "description": "an invalid recording, or the assessment failed"},
    },
)
async def assess_only(
    request: Request,
    principal: IngestDep,
    settings: SettingsDep,
    vehicle_type: Annotated[
        VehicleType | None, Query(description="the vehicle type when the consist does not say")
    ] = None,
) -> JSONResponse:
    """The per-wheel assessment (every field of ``scalewatch assess --json``) of the pass in the
    body; nothing is stored, no job, no alarm."""
    cap = principal.max_upload_bytes or settings.max_upload_bytes
    sent_type = request.headers.get("content-type") or "application/json"
    raw_format = "json" if sent_type.lower().startswith("application/json") else "mcap"
    try:
        spooled = await storage.spool_body(request.stream(), settings.tmp_dir, cap, sent_type)
    except storage.UploadTooLarge as exc:
        raise error(413, "too_large", str(exc)) from exc
    except storage.BadUpload as exc:
        raise error(422, "bad_upload", str(exc)) from exc
    try:
        recording = await run_in_threadpool(
            validate, spooled.path, raw_format, settings.max_pass_duration_s
        )
        rows = await run_in_threadpool(assess, recording, vehicle_type=vehicle_type)
    except RecordingError as exc:
        raise error(422, exc.code.value, exc.message) from exc
    except AssessmentFailed as exc:
        raise error(422, exc.code, exc.message) from exc
    finally:
        spooled.discard()
    meta = recording.metadata
    from detector.passes import datetime_from_ns

    body = {
        "station_id": meta.station_id,
        "recorded_at": datetime_from_ns(recording.start_time_ns),
        "direction": meta.direction,
        "train_id": meta.train_id,
        "wheels": rows,
    }
    return JSONResponse(jsonable_encoder(body))
