"""``SCALEWATCH_REQUIRE_ALL=1`` (CI) turns every skip into a failure: a test skipped while it runs
and a module skipped while it is collected (tests/conftest.py). Each case runs a small test file
in a pytest of its own, with this suite's conftest loaded as a plugin."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

RUN_TIME_SKIP = """
import pytest

def test_skipped_while_running():
    pytest.skip("no such service here")
"""

COLLECTION_SKIP = """
import pytest

pytest.importorskip("scalewatch_no_such_module")

def test_never_collected():
    pass
"""


def _run(tmp_path: Path, source: str, require_all: bool) -> subprocess.CompletedProcess[str]:
    test_file = tmp_path / "test_case.py"
    test_file.write_text(source)
    env = {k: v for k, v in os.environ.items() if k != "SCALEWATCH_REQUIRE_ALL"}
    if require_all:
        env["SCALEWATCH_REQUIRE_ALL"] = "1"
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "tests.conftest", "-q", "-rA", "--rootdir",
         str(tmp_path), "-c", os.devnull, str(test_file)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("source", "exit_code"),
    # a failed collection stops the session before any test runs: pytest's "interrupted"
    [(RUN_TIME_SKIP, pytest.ExitCode.TESTS_FAILED), (COLLECTION_SKIP, pytest.ExitCode.INTERRUPTED)],
    ids=["run-time", "collection"],
)
def test_a_skip_fails_when_everything_is_required(
    tmp_path: Path, source: str, exit_code: int
) -> None:
    proc = _run(tmp_path, source, require_all=True)
    assert proc.returncode == exit_code, proc.stdout + proc.stderr
    assert "SCALEWATCH_REQUIRE_ALL=1 forbids skips" in proc.stdout, proc.stdout


@pytest.mark.parametrize(
    ("source", "exit_code"),
    [(RUN_TIME_SKIP, pytest.ExitCode.OK), (COLLECTION_SKIP, pytest.ExitCode.NO_TESTS_COLLECTED)],
    ids=["run-time", "collection"],
)
def test_a_skip_stays_a_skip_otherwise(tmp_path: Path, source: str, exit_code: int) -> None:
    proc = _run(tmp_path, source, require_all=False)
    assert proc.returncode == exit_code, proc.stdout + proc.stderr
    assert "1 skipped" in proc.stdout, proc.stdout
