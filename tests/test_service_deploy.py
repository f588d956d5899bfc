"""docker-compose.yml against the code, read by Compose's own parser (``docker-compose config``,
Debian's package; ``.ci/run`` installs it): commands the CLI accepts, settings the service
reads, one image, health checks that mean ready, the secret from the env file. The worker's
health check is run for real against a running ``scalewatch worker``."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from sqlalchemy.engine import make_url

from service.cli import make_parser
from service.settings import Settings
from tests.service_helpers import ROOT, scalewatch, service_env, wait_for

PASSWORD = "compose-test-7f3a"


def _compose_config(project: Path) -> subprocess.CompletedProcess[str]:
    binary = shutil.which("docker-compose")
    if binary is None:
        pytest.skip("no docker-compose: apt-get install docker-compose (.ci/run does)")
    return subprocess.run(
        [binary, "--project-directory", str(project), "-f", str(project / "docker-compose.yml"),
         "config"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip


def _project(tmp_path: Path, env: str | None) -> Path:
    shutil.copy(ROOT / "docker-compose.yml", tmp_path / "docker-compose.yml")
    shutil.copy(ROOT / "Dockerfile", tmp_path / "Dockerfile")
    if env is not None:
        (tmp_path / ".env").write_text(env)
    return tmp_path


@pytest.fixture(scope="module")
def compose(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The resolved configuration, with the password set in the project's .env."""
    project = _project(tmp_path_factory.mktemp("compose"), f"SCALEWATCH_DB_PASSWORD={PASSWORD}\n")
    proc = _compose_config(project)
    assert proc.returncode == 0, proc.stderr
    return yaml.safe_load(proc.stdout)  # type: ignore[no-any-return]


@pytest.mark.parametrize(("service", "command"), [("api", "serve"), ("worker", "worker")])
def test_compose_service_runs_a_command_with_settings_the_code_reads(
    compose: dict[str, Any], service: str, command: str
) -> None:
    spec = compose["services"][service]
    args = make_parser().parse_args(spec["command"][1:])
    assert spec["command"][0] == "scalewatch" and args.command == command
    env = {k: v for k, v in spec["environment"].items() if k != "SCALEWATCH_DB_PASSWORD"}
    fields = {name.upper() for name in Settings.model_fields}
    for name in env:
        assert name.startswith("SCALEWATCH_"), name
        assert name.removeprefix("SCALEWATCH_") in fields, f"{name} is not a setting"
    settings = Settings.model_validate(
        {k.removeprefix("SCALEWATCH_").lower(): v for k, v in env.items()}
    )
    assert settings.runs_embedded_worker is False
    url = make_url(settings.resolved_database_url)
    pg_env = compose["services"]["postgres"]["environment"]
    assert url.get_backend_name() == "postgresql" and url.host == "postgres"
    assert (url.username, url.password, url.database) == (
        pg_env["POSTGRES_USER"],
        pg_env["POSTGRES_PASSWORD"],
        pg_env["POSTGRES_DB"],
    )
    assert url.password == PASSWORD  # from the .env, not from the compose file
    assert spec["depends_on"]["postgres"]["condition"] == "service_healthy"
    mounts = dict(v.split(":")[:2] for v in spec["volumes"])
    assert mounts["scalewatch-data"] == str(settings.data_dir)
    assert set(mounts) <= set(compose["volumes"])


def test_compose_builds_one_image_for_api_and_workers(compose: dict[str, Any]) -> None:
    api, worker = compose["services"]["api"], compose["services"]["worker"]
    assert api["image"] == worker["image"] == "scalewatch:local"
    assert api["build"] == worker["build"]  # one context, one tag: built once, shared


def test_compose_keeps_postgresql_off_the_host(compose: dict[str, Any]) -> None:
    assert "ports" not in compose["services"]["postgres"]
    api_ports = compose["services"]["api"]["ports"]
    assert [p.split(":")[0] for p in api_ports] == ["127.0.0.1"]
    assert "worker" not in [p for s in compose["services"].values() for p in s.get("ports", [])]


def test_compose_health_checks_mean_ready(compose: dict[str, Any]) -> None:
    api = compose["services"]["api"]
    assert "/readyz" in " ".join(api["healthcheck"]["test"])
    args = make_parser().parse_args(api["command"][1:])
    assert args.host == "0.0.0.0" and api["ports"][0].endswith(f":{args.port}/tcp")
    worker = compose["services"]["worker"]
    check = worker["healthcheck"]["test"]
    assert check[0] == "CMD" and check[1] == "scalewatch"
    assert make_parser().parse_args(check[2:]).healthcheck is True
    assert worker["environment"]["SCALEWATCH_WORKER_HEARTBEAT_FILE"].startswith("/")


def test_compose_without_the_password_stops_and_names_it(tmp_path: Path) -> None:
    raw = (ROOT / "docker-compose.yml").read_text()
    assert PASSWORD not in raw and "POSTGRES_PASSWORD: scalewatch" not in raw
    proc = _compose_config(_project(tmp_path, "# no password\n"))
    assert proc.returncode != 0
    assert "SCALEWATCH_DB_PASSWORD" in proc.stderr, proc.stderr


def test_env_example_names_the_password_and_is_not_the_ignored_env() -> None:
    example = (ROOT / ".env.example").read_text()
    assert "SCALEWATCH_DB_PASSWORD=" in example
    assert "/.env" in (ROOT / ".gitignore").read_text().splitlines()


def test_dockerfile_installs_the_service_beside_its_migrations() -> None:
    text = (ROOT / "Dockerfile").read_text()
    for part in ("service", "detector", "simulator", "migrations", "alembic.ini"):
        assert f"COPY {part}" in text or f" {part} " in text, part
    assert "pip install --no-cache-dir -e '.[postgres]'" in text


def test_worker_healthcheck_follows_the_running_workers_heartbeat(tmp_path: Path) -> None:
    heartbeat = tmp_path / "worker.alive"
    env = service_env(tmp_path / "data", "", worker_heartbeat_file=heartbeat, worker_poll_s=0.1)
    assert scalewatch("worker", "--healthcheck", env=env).returncode == 1  # no worker yet
    worker = subprocess.Popen(
        [sys.executable, "-m", "service.cli", "worker"],
        env=env, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_for(heartbeat.exists, timeout=120)
        healthy = scalewatch("worker", "--healthcheck", env=env)
        assert healthy.returncode == 0, healthy.stderr
    finally:
        worker.terminate()
        worker.wait(timeout=60)
    stale = time.time() - 3600
    os.utime(heartbeat, (stale, stale))  # a worker that stopped turning an hour ago
    unhealthy = scalewatch("worker", "--healthcheck", env=env)
    assert unhealthy.returncode == 1 and "last heartbeat" in unhealthy.stderr
