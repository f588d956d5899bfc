"""``scalewatch upload DIR --url URL --key KEY``: send a directory of recordings to a service.

Every ``*.mcap`` and ``*.json`` file under DIR (sorted, hidden files skipped) is hashed; a file
the service already has (``GET /api/v1/passes/sha256/{sha256}``) is skipped, the others are
POSTed one by one with ``Idempotency-Key: sha256-<sha256>``, so that a retry after a lost answer
never stores a pass twice. A journal in DIR (``.scalewatch-upload.json``: path, size, mtime,
sha256, pass id) is written after every file: a run stopped at any point (Ctrl-C, a crash)
resumes where it stopped, without hashing or asking again about what it had sent.

Exit code: 0 when every file is on the service, 1 when some were refused or could not be sent,
2 for a bad option.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from service.cli.errors import EXIT_USAGE, UsageError

JOURNAL = ".scalewatch-upload.json"
CONTENT_TYPES = {".mcap": "application/vnd.mcap", ".json": "application/json"}
RETRIES = 4


class UploadError(Exception):
    """The service cannot be reached or keeps failing."""


@dataclass
class Tally:
    uploaded: int = 0
    skipped: int = 0
    rejected: list[dict[str, Any]] = field(default_factory=list)


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "upload",
        help="upload a directory of recorded passes to a service",
        description="Upload every *.mcap and *.json file under DIR to a Scalewatch service, "
        "skipping what it already has (by SHA-256); a stopped run resumes.",
    )
    p.add_argument("directory", type=Path, metavar="DIR")
    p.add_argument("--url", required=True, help="the service, e.g. http://127.0.0.1:8000")
    p.add_argument("--key", default=None, help="an ingest API key (default: $SCALEWATCH_API_KEY)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--timeout-s", type=float, default=120.0, help="per request [s]")
    p.set_defaults(handler=run)


def files_under(directory: Path) -> list[Path]:
    return sorted(
        p
        for p in directory.rglob("*")
        if p.suffix.lower() in CONTENT_TYPES
        and p.is_file()
        and not any(part.startswith(".") for part in p.relative_to(directory).parts)
    )


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        while chunk := f.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


class Client:
    """The service's HTTP client (httpx, one connection kept alive across files); every
    request is retried with back-off on connection errors and on 5xx / 429. Redirects are
    not followed (a 3xx is an answer, as the service never sends one)."""

    def __init__(self, url: str, key: str, timeout_s: float) -> None:
        parsed = urllib.parse.urlsplit(url)
        if parsed.scheme not in ("http", "https") or not parsed.hostname:
            raise ValueError(f"--url: {url!r} is not an http(s) URL")
        self.base = url.rstrip("/")
        self.key = key
        self.timeout_s = timeout_s
        self.http = httpx.Client(timeout=httpx.Timeout(timeout_s), follow_redirects=False)

    def close(self) -> None:
        self.http.close()

    def request(
        self,
        method: str,
        path: str,
        body: bytes | None = None,
        headers: dict[str, str] | None = None,
    ) -> tuple[int, dict[str, Any]]:
        """One request, retried with back-off on connection errors and 5xx / 429."""
        all_headers = {"Authorization": f"Bearer {self.key}", **(headers or {})}
        problem = ""
        for attempt in range(RETRIES):
            try:
                answer = self.http.request(
                    method, self.base + path, content=body, headers=all_headers
                )
                if answer.status_code < 500 and answer.status_code != 429:
                    try:
                        document = answer.json() if answer.content else {}
                    except ValueError:
                        document = {}
                    return answer.status_code, document
                problem = f"HTTP {answer.status_code}"
                try:
                    wait = float(answer.headers.get("Retry-After") or 2**attempt)
                except ValueError:
                    wait = 2.0**attempt
            except httpx.TransportError as exc:
                problem = f"{type(exc).__name__}: {exc}"
                wait = 2.0**attempt
            if attempt < RETRIES - 1:
                time.sleep(min(wait, 30.0))
        raise UploadError(f"{method} {path}: {problem} after {RETRIES} tries")


def _load_journal(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _save_journal(path: Path, journal: dict[str, Any]) -> None:
    temp = path.with_suffix(".tmp")
    temp.write_text(json.dumps(journal, indent=0, sort_keys=True))
    os.replace(temp, path)


def upload_directory(
    directory: Path, client: Client, *, progress: bool = True, out: Any = sys.stderr
) -> Tally:
    from tqdm import tqdm

    files = files_under(directory)
    journal_path = directory / JOURNAL
    journal = _load_journal(journal_path)
    tally = Tally()
    total = sum(p.stat().st_size for p in files)
    with tqdm(
        total=total, unit="B", unit_scale=True, disable=not progress, file=out, desc="upload"
    ) as bar:
        for path in files:
            name = path.relative_to(directory).as_posix()
            stat = path.stat()
            entry = journal.get(name)
            if (
                isinstance(entry, dict)
                and entry.get("size") == stat.st_size
                and entry.get("mtime_ns") == stat.st_mtime_ns
                and entry.get("pass_id")
            ):
                tally.skipped += 1
                bar.update(stat.st_size)
                continue
            sha = sha256_of(path)
            code, found = client.request("GET", f"/api/v1/passes/sha256/{sha}")
            if code == 200:
                tally.skipped += 1
            else:
                if code not in (404,):
                    raise UploadError(f"GET /api/v1/passes/sha256/…: HTTP {code} {found}")
                code, found = client.request(
                    "POST",
                    "/api/v1/passes",
                    path.read_bytes(),
                    {
                        "Content-Type": CONTENT_TYPES[path.suffix.lower()],
                        "Idempotency-Key": f"sha256-{sha}",
                    },
                )
                if code in (200, 202):
                    tally.uploaded += code == 202
                    tally.skipped += code == 200
                elif code in (401, 403):
                    raise UploadError(f"the key is refused: {_said(found.get('detail'))}")
                else:
                    detail = found.get("detail") if isinstance(found, dict) else None
                    tally.rejected.append({"file": name, "status": code, "detail": detail})
                    bar.update(stat.st_size)
                    continue
            journal[name] = {
                "size": stat.st_size,
                "mtime_ns": stat.st_mtime_ns,
                "sha256": sha,
                "pass_id": found.get("id"),
            }
            _save_journal(journal_path, journal)
            bar.update(stat.st_size)
    return tally


def run(args: argparse.Namespace) -> int:
    try:
        return _run(args)
    except UsageError as exc:
        print(f"scalewatch upload: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _run(args: argparse.Namespace) -> int:
    key = args.key or os.environ.get("SCALEWATCH_API_KEY")
    if not key:
        raise UsageError("give --key or set SCALEWATCH_API_KEY")
    if not args.directory.is_dir():
        raise UsageError(f"{args.directory} is not a directory")
    try:
        client = Client(args.url, key, args.timeout_s)
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    try:
        tally = upload_directory(
            args.directory, client, progress=not (args.no_progress or args.json)
        )
    except UploadError as exc:
        print(f"scalewatch upload: {exc} (run it again to resume)", file=sys.stderr)
        return 1
    finally:
        client.close()
    summary = {
        "uploaded": tally.uploaded,
        "skipped": tally.skipped,
        "rejected": len(tally.rejected),
        "refused": tally.rejected,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"uploaded {tally.uploaded}, skipped {tally.skipped} (already there), "
            f"rejected {len(tally.rejected)}"
        )
        for item in tally.rejected:
            print(
                f"  {item['file']}: HTTP {item['status']} {_said(item['detail'])}", file=sys.stderr
            )
    return 1 if tally.rejected else 0


def _said(detail: object) -> str:
    """The service's error detail (``{"code", "message"}``, the Error schema) as one line:
    ``code: message``; anything else as it came."""
    if isinstance(detail, dict) and "code" in detail:
        message = detail.get("message")
        return f"{detail['code']}: {message}" if message else str(detail["code"])
    return "" if detail is None else str(detail)
