"""Raw recordings on disk: stream an upload to a temporary file, then keep it by its sha256.

An upload is written to ``<data_dir>/tmp`` while its SHA-256 and size are computed, and refused
(:class:`UploadTooLarge`) as soon as it passes the size cap, so that no body is ever held in
memory. A valid file is fsynced and renamed to ``<data_dir>/raw/<aa>/<sha256>.<ext>`` (the same
file system, so the rename is atomic) and the folder fsynced, before its row is committed: a
stored pass always has its file. A crash in between leaves at most a file without a row, which the
next upload of the same bytes replaces; the temporary files (``*.part``) a crash leaves behind
are removed when ``scalewatch serve`` starts (:func:`clean_partials`).
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from python_multipart.exceptions import FormParserError
from python_multipart.multipart import MultipartParser, parse_options_header

EXTENSIONS = {"mcap": "mcap", "json": "json"}
PART_PREFIX, PART_SUFFIX = "upload-", ".part"
"""Names of the temporary files uploads are streamed to, in ``<data_dir>/tmp``."""

log = logging.getLogger("scalewatch.storage")


def is_multipart(content_type: str) -> bool:
    """Whether a Content-Type names a multipart form (media types are case-insensitive)."""
    return content_type.strip().lower().startswith("multipart/form-data")


class UploadTooLarge(Exception):
    """The body is larger than the configured cap."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        super().__init__(f"the body is larger than the limit of {limit} bytes")


class BadUpload(Exception):
    """A body that is not a usable upload (e.g. a multipart form without a file)."""


@dataclass
class Spooled:
    """An upload written to a temporary file."""

    path: Path
    sha256: str
    size: int
    filename: str | None = None

    def discard(self) -> None:
        """Remove the temporary file (nothing is kept of a refused upload)."""
        self.path.unlink(missing_ok=True)


@dataclass
class _Sink:
    stream: IO[bytes]
    max_bytes: int
    digest: hashlib._Hash = field(default_factory=hashlib.sha256)
    size: int = 0

    def write(self, data: bytes) -> None:
        self.size += len(data)
        if self.size > self.max_bytes:
            raise UploadTooLarge(self.max_bytes)
        self.digest.update(data)
        self.stream.write(data)


def clean_partials(tmp_dir: Path) -> int:
    """Remove the temporary upload files (``upload-*.part``) a crash left in ``tmp_dir``; how
    many. Call it at start-up, before any upload is taken (no upload is then in flight)."""
    removed = 0
    if not tmp_dir.is_dir():
        return 0
    for path in tmp_dir.glob(f"{PART_PREFIX}*{PART_SUFFIX}"):
        try:
            if path.is_file() and not path.is_symlink():
                path.unlink()
                removed += 1
        except OSError as exc:  # another process removed it, or no permission: leave it
            log.warning("cannot remove the partial upload %s: %s", path.name, exc)
    return removed


def _temp_file(tmp_dir: Path) -> tuple[IO[bytes], Path]:
    tmp_dir.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=PART_PREFIX, suffix=PART_SUFFIX, dir=tmp_dir)
    return os.fdopen(handle, "wb"), Path(name)


async def spool_body(
    chunks: AsyncIterator[bytes], tmp_dir: Path, max_bytes: int, content_type: str
) -> Spooled:
    """Write a request body (raw, or the file part of a multipart form) to a temporary file.

    ``content_type`` is the request's header as sent (a multipart boundary is case-sensitive).

    Raises
    ------
    UploadTooLarge
        Past ``max_bytes`` of body; the temporary file is removed.
    BadUpload
        A multipart form without a file part, or a body that does not parse as one.
    """
    stream, path = _temp_file(tmp_dir)
    try:
        with stream:
            sink = _Sink(stream, max_bytes)
            if is_multipart(content_type):
                filename = await _spool_multipart(chunks, content_type, sink, max_bytes)
            else:
                filename = None
                async for chunk in chunks:
                    sink.write(chunk)
            stream.flush()
            os.fsync(stream.fileno())
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return Spooled(path=path, sha256=sink.digest.hexdigest(), size=sink.size, filename=filename)


class _PartHeaders:
    """Callbacks of the multipart parser that collect each part's headers; subclasses take
    the parts' data (``on_part_data``, ``on_part_end``) and say what a part is
    (``on_headers_finished``, with :meth:`disposition`)."""

    def __init__(self) -> None:
        self.headers: dict[bytes, bytes] = {}
        self.field = b""
        self.value = b""

    def callbacks(self) -> dict[str, Callable[..., None]]:
        return {
            "on_part_begin": self.on_part_begin,
            "on_header_field": self.on_header_field,
            "on_header_value": self.on_header_value,
            "on_header_end": self.on_header_end,
            "on_headers_finished": self.on_headers_finished,
            "on_part_data": self.on_part_data,
            "on_part_end": self.on_part_end,
        }

    def on_part_begin(self) -> None:
        self.headers = {}

    def on_header_field(self, data: bytes, start: int, end: int) -> None:
        self.field += data[start:end]

    def on_header_value(self, data: bytes, start: int, end: int) -> None:
        self.value += data[start:end]

    def on_header_end(self) -> None:
        self.headers[self.field.lower()] = self.value
        self.field = self.value = b""

    @property
    def open_part(self) -> bool:
        """Whether a part was begun and not ended (the body stopped inside it)."""
        return False

    def disposition(self) -> dict[bytes, bytes]:
        """The part's Content-Disposition options (``name``, ``filename``)."""
        _, options = parse_options_header(self.headers.get(b"content-disposition", b""))
        return options

    def on_headers_finished(self) -> None:
        raise NotImplementedError

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        raise NotImplementedError

    def on_part_end(self) -> None:
        raise NotImplementedError


async def _feed_multipart(
    chunks: AsyncIterator[bytes], content_type: str, parts: _PartHeaders, max_bytes: int
) -> None:
    """Run the body through the multipart parser with ``parts``' callbacks, capped at
    ``max_bytes`` (:class:`UploadTooLarge`). The boundary is taken from ``content_type`` as
    sent: its case is kept (``----WebKitFormBoundaryAbC123``). A body that does not parse is
    :class:`BadUpload`."""
    _, options = parse_options_header(content_type)
    boundary = options.get(b"boundary")
    if not boundary:
        raise BadUpload("multipart/form-data without a boundary")
    if len(boundary) > 200:  # RFC 2046 allows 70; a few more are tolerated
        raise BadUpload(f"the multipart boundary is {len(boundary)} characters long (RFC 2046: 70)")
    try:
        parser = MultipartParser(boundary, parts.callbacks())  # type: ignore[arg-type]
        total = 0
        async for chunk in chunks:
            total += len(chunk)
            if total > max_bytes:
                raise UploadTooLarge(max_bytes)
            parser.write(chunk)
        parser.finalize()
    except (FormParserError, ValueError) as exc:
        raise BadUpload(f"the body is not a multipart form with that boundary: {exc}") from exc
    if parts.open_part:
        raise BadUpload("the multipart body ends inside a part (no closing boundary)")


class _FilePart(_PartHeaders):
    """Callbacks of the multipart parser that send the first file part to a sink."""

    def __init__(self, sink: _Sink) -> None:
        super().__init__()
        self.sink = sink
        self.taking = False
        self.seen = False
        self.done = False
        self.filename: str | None = None

    def on_part_begin(self) -> None:
        super().on_part_begin()
        self.taking = False

    def on_headers_finished(self) -> None:
        disposition = self.disposition()
        name, filename = disposition.get(b"name"), disposition.get(b"filename")
        if not self.done and (name == b"file" or filename is not None):
            self.taking = self.seen = True
            self.filename = filename.decode(errors="replace") if filename else None

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self.taking:
            self.sink.write(data[start:end])

    def on_part_end(self) -> None:
        if self.taking:
            self.done, self.taking = True, False

    @property
    def open_part(self) -> bool:
        return self.taking


async def _spool_multipart(
    chunks: AsyncIterator[bytes], content_type: str, sink: _Sink, max_bytes: int
) -> str | None:
    """Stream the first file part (field ``file``, or any part with a filename) into ``sink``."""
    part = _FilePart(sink)
    await _feed_multipart(chunks, content_type, part, max_bytes)
    if not part.seen:
        raise BadUpload("the multipart form has no file part (send the recording as 'file')")
    return part.filename


def raw_relative_path(sha256: str, raw_format: str) -> str:
    """Where a raw file of this sha256 lives, relative to the data directory."""
    return f"raw/{sha256[:2]}/{sha256}.{EXTENSIONS[raw_format]}"


def keep(spooled: Spooled, data_dir: Path, relative: str) -> Path:
    """Move a validated upload into place, durably (file and folder fsynced)."""
    target = data_dir / relative
    target.parent.mkdir(parents=True, exist_ok=True)
    os.chmod(spooled.path, 0o644)
    os.replace(spooled.path, target)
    _fsync_dir(target.parent)
    return target


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# --- batches: many files in one request ---------------------------------------------------


class _Parts(_PartHeaders):
    """Callbacks of the multipart parser that write every file part to its own temporary file."""

    def __init__(self, tmp_dir: Path, max_bytes: int) -> None:
        super().__init__()
        self.tmp_dir = tmp_dir
        self.max_bytes = max_bytes
        self.current: tuple[IO[bytes], Path, _Sink, str] | None = None
        self.done: list[Spooled] = []

    def on_headers_finished(self) -> None:
        disposition = self.disposition()
        filename = disposition.get(b"filename")
        if filename is None:
            return
        stream, path = _temp_file(self.tmp_dir)
        name = filename.decode(errors="replace") or f"part-{len(self.done) + 1}"
        self.current = (stream, path, _Sink(stream, self.max_bytes), name)

    def on_part_data(self, data: bytes, start: int, end: int) -> None:
        if self.current is not None:
            self.current[2].write(data[start:end])

    def on_part_end(self) -> None:
        if self.current is None:
            return
        stream, path, sink, name = self.current
        self.current = None
        stream.close()
        self.done.append(Spooled(path, sink.digest.hexdigest(), sink.size, name))

    @property
    def open_part(self) -> bool:
        return self.current is not None

    def discard(self) -> None:
        if self.current is not None:
            self.current[0].close()
            self.current[1].unlink(missing_ok=True)
            self.current = None
        for spooled in self.done:
            spooled.discard()


async def spool_parts(
    chunks: AsyncIterator[bytes], tmp_dir: Path, max_bytes: int, content_type: str
) -> list[Spooled]:
    """Every file part of a multipart body, each in its own temporary file (``filename`` set).

    ``max_bytes`` caps the whole body (:class:`UploadTooLarge`); nothing is kept then. A form
    without any file part is :class:`BadUpload`.
    """
    parts = _Parts(tmp_dir, max_bytes)
    try:
        await _feed_multipart(chunks, content_type, parts, max_bytes)
    except BaseException:
        parts.discard()
        raise
    if not parts.done:
        raise BadUpload("the multipart form has no file part (a part with a filename)")
    return parts.done


class UnsafeEntry(Exception):
    """An archive entry that would land outside the archive (absolute path, ``..``) or is not
    a regular file (a link, a device)."""


def safe_entry_name(name: str) -> str:
    """The entry's name if it stays inside the archive; else :class:`UnsafeEntry`."""
    if not name or name.startswith(("/", "\\")) or (len(name) > 1 and name[1] == ":"):
        raise UnsafeEntry(f"{name!r}: an absolute path")
    if any(part == ".." for part in name.replace("\\", "/").split("/")):
        raise UnsafeEntry(f"{name!r}: a path with '..'")
    return name


def spool_stream(source: IO[bytes], tmp_dir: Path, max_bytes: int, name: str) -> Spooled:
    """Copy a file-like object to a temporary file, hashing it (at most ``max_bytes``)."""
    stream, path = _temp_file(tmp_dir)
    try:
        with stream:
            sink = _Sink(stream, max_bytes)
            while chunk := source.read(1 << 20):
                sink.write(chunk)
    except BaseException:
        path.unlink(missing_ok=True)
        raise
    return Spooled(path, sink.digest.hexdigest(), sink.size, name)
