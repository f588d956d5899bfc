"""A bounded Schemathesis run of the whole OpenAPI description against a real server.

``scalewatch serve --demo`` on SQLite and on PostgreSQL (a demo pass assessed first, so that
passes, jobs, vehicles, wheels and alarms exist), then ``schemathesis run`` of its
``/openapi.json`` with an admin key: every operation, every phase (the spec's examples, its
boundaries, random data, and stateful sequences), a fixed number of examples per operation and a
fixed seed. Every check runs (``--checks all``): no server error, every answer's status, content
type, headers and body as the description documents them, schema-invalid requests refused,
schema-valid ones accepted — except where the description cannot say what a valid request is
(the content of a recording, an ``Idempotency-Key`` used before, a webhook URL the operator's
policy refuses, an event or a selection the route checks itself): those operations may also
answer 413 or 422 to a schema-valid request.

The run's figures (operations, test cases, failures) are printed (``pytest -s``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.service_helpers import Server, database_for, scalewatch, wait_for

pytest.importorskip("schemathesis")

EXAMPLES = 20
"""Examples per operation and phase."""
SEED = 20261221
SEMANTIC_REFUSALS = {
    "/api/v1/passes": "POST",
    "/api/v1/passes/batch": "POST",
    "/api/v1/assess": "POST",
    "/api/v1/webhooks": "POST",
    "/api/v1/passes/reassess": "POST",
    "/api/v1/vehicles/{vehicle_id}/events": "POST",
}
"""Operations whose valid bodies the description cannot describe (see the module's doc)."""
EXPECTED = ["2XX", "3XX", "401", "403", "404", "409", "413", "422", "429"]
SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")


def _config(key: str, victim_key_id: int) -> str:
    lines = [
        "[auth.openapi.HTTPBearer]",
        f'bearer = "{key}"',
        "",
        # revoking keys: only the one made for it (the admin key of the run stays valid)
        "[[operations]]",
        'include-path = "/api/v1/keys/{key_id}"',
        'include-method = "DELETE"',
        f"parameters = {{ key_id = {victim_key_id} }}",
    ]
    for path, method in SEMANTIC_REFUSALS.items():
        lines += [
            "",
            "[[operations]]",
            f'include-path = "{path}"',
            f'include-method = "{method}"',
            f"checks.positive_data_acceptance.expected-statuses = {json.dumps(EXPECTED)}",
        ]
    return "\n".join(lines) + "\n"


@pytest.fixture(params=["sqlite", "postgresql"])
def demo_server(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[tuple[Server, str]]:
    data_dir = tmp_path / "data"
    url = database_for(request, data_dir)
    # first the demo passes, one of them at least assessed by the embedded worker (wheels,
    # vehicles, alarms)...
    seeding = Server(data_dir, url, settings={"embedded_worker": True}, args=("--demo",))
    try:
        seeding.start(timeout=300)  # the demo passes are ingested before it answers
        created = scalewatch("keys", "create", "--role", "admin", env=seeding.env)
        assert created.returncode == 0, created.stderr
        key = created.stdout.strip()

        def processed() -> bool:
            answer = seeding.get("/api/v1/passes?status=processed", key)
            return answer.status == 200 and answer.json()["total"] >= 1

        wait_for(processed, timeout=600, step=1.0)
    finally:
        seeding.stop()
    # ...then the server under test, without a worker (reassessments stay queued)
    server = Server(data_dir, url, settings={"embedded_worker": False})
    try:
        server.start(timeout=300)
        yield server, key
    finally:
        server.stop()


def test_schemathesis_finds_no_server_error_and_no_schema_violation(
    demo_server: tuple[Server, str], tmp_path: Path
) -> None:
    server, key = demo_server
    victim = server.request(
        "POST",
        "/api/v1/keys",
        json.dumps({"role": "read", "name": "revoked by schemathesis"}).encode(),
        key=key,
        headers={"Content-Type": "application/json"},
    )
    assert victim.status == 201, victim.body
    config = tmp_path / "schemathesis.toml"
    config.write_text(_config(key, victim.json()["id"]))
    report = tmp_path / "schemathesis.json"
    command = [
        str(SCHEMATHESIS),
        "--config-file",
        str(config),
        "run",
        f"{server.base}/openapi.json",
        "--checks",
        "all",
        "--max-examples",
        str(EXAMPLES),
        "--seed",
        str(SEED),
        "--workers",
        "1",
        "--request-timeout",
        "60",
        "--suppress-health-check",
        "all",
        "--generation-database",
        "none",
        "--report",
        "json",
        "--report-json-path",
        str(report),
        "--no-color",
    ]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=1200, cwd=tmp_path)
    results = json.loads(report.read_text())
    operations, cases = results["operations"], results["test_cases"]
    print(
        f"\nschemathesis {results['schemathesis_version']}: {operations['tested']} of "
        f"{operations['total']} operations, {cases['generated']} test cases, "
        f"{cases['unique_failures']} unique failures, {len(results['errors'])} errors, "
        f"{results['running_time']:.0f} s"
    )
    assert proc.returncode == 0, proc.stdout[-20_000:] + proc.stderr[-5_000:]
    assert operations["tested"] == operations["total"], operations
    assert cases["unique_failures"] == 0 and not results["failures"], results["failures"]
    assert not results["errors"], results["errors"]
