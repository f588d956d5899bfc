"""``scalewatch keys``: the key alone on stdout, stored hashed; ``serve`` and ``worker`` options."""

from __future__ import annotations

import re
import sqlite3
import subprocess
import sys
from pathlib import Path

from service.api.auth import hash_key
from service.cli import make_parser
from tests.service_helpers import scalewatch, service_env


def test_keys_create_prints_the_key_alone_and_stores_its_hash(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    env = service_env(tmp_path / "elsewhere", "")
    proc = scalewatch("keys", "create", "--role", "ingest", "--data-dir", str(data_dir), env=env)
    assert proc.returncode == 0, proc.stderr
    assert re.fullmatch(r"sw_[A-Za-z0-9_-]{43}\n", proc.stdout), proc.stdout
    key = proc.stdout.strip()
    with sqlite3.connect(data_dir / "scalewatch.db") as db:
        rows = db.execute("SELECT key_hash, role, prefix FROM api_keys").fetchall()
    assert rows == [(hash_key(key), "ingest", key[:10])]
    assert key not in (data_dir / "scalewatch.db").read_bytes().decode(errors="replace")
    listing = scalewatch("keys", "list", "--data-dir", str(data_dir), env=env)
    assert listing.returncode == 0 and "ingest" in listing.stdout
    assert key not in listing.stdout


def test_keys_create_refuses_an_unknown_role(tmp_path: Path) -> None:
    env = service_env(tmp_path / "data", "")
    proc = scalewatch("keys", "create", "--role", "root", env=env)
    assert proc.returncode == 2 and "invalid choice: 'root'" in proc.stderr
    assert proc.stdout == ""


def test_serve_and_worker_options() -> None:
    args = make_parser().parse_args(
        ["serve", "--host", "0.0.0.0", "--port", "9000", "--data-dir", "/srv", "--demo"]
    )
    assert (args.host, args.port, str(args.data_dir), args.demo) == ("0.0.0.0", 9000, "/srv", True)
    args = make_parser().parse_args(["worker", "--once"])
    assert args.once is True and args.data_dir is None


def test_keys_refuse_to_make_a_database_silently_in_another_directory(tmp_path: Path) -> None:
    """Run from a directory that is not the service's, on the default settings, ``keys create``
    names where it looked and makes nothing (the key would be one the service never sees)."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {
        k: v for k, v in service_env(tmp_path / "data", "").items() if k != "SCALEWATCH_DATA_DIR"
    }
    proc = subprocess.run(
        [sys.executable, "-m", "service.cli", "keys", "create", "--role", "admin"],
        cwd=elsewhere, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stdout == "", proc.stdout
    assert f"no Scalewatch database in {elsewhere / 'data'}" in proc.stderr, proc.stderr
    assert not (elsewhere / "data").exists()


def test_keys_create_says_where_it_stored_the_key(tmp_path: Path) -> None:
    data_dir = tmp_path / "data"
    proc = scalewatch("keys", "create", "--role", "read", env=service_env(data_dir, ""))
    assert proc.returncode == 0, proc.stderr
    assert f"stored in database sqlite:///{data_dir / 'scalewatch.db'}" in proc.stderr
    assert f"(data directory {data_dir})" in proc.stderr
