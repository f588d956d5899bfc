"""The import contracts of pyproject.toml hold: ``lint-imports`` (import-linter) exits 0.

The contracts (``[tool.importlinter]``): ``service → detector → simulator``; inside the service
``cli → api → pipeline → fleet → settings → integrations → store | plots`` (every package of the
service in one of them); ``service.api``'s ``app → routes → deps`` with no router importing
another; no command module of ``service.cli`` importing another; no import cycle between the
modules of any package of the service (docs/development.md, "Who may import whom").

A broken contract fails the test with its name and the import chains that break it; a copy of
the tree with an upward import and a cycle proves that the contracts are checked at all.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("service", "detector", "simulator")


def _lint_imports() -> str:
    beside = Path(sys.executable).with_name("lint-imports")
    found = str(beside) if beside.exists() else shutil.which("lint-imports")
    assert found, "lint-imports is not installed: pip install -e '.[dev]' (import-linter)"
    return found


def _run(cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [_lint_imports(), "--no-cache", "--no-logo"],
        cwd=cwd,
        env={**os.environ, "COLUMNS": "400", "NO_COLOR": "1", **(env or {})},
        capture_output=True,
        text=True,
        timeout=300,
    )


def _broken(output: str) -> list[str]:
    """The names of the contracts ``lint-imports`` reports broken."""
    return re.findall(r"^(.+?) BROKEN$", output, flags=re.M)


def test_the_import_contracts_are_kept() -> None:
    proc = _run(ROOT)
    output = proc.stdout + proc.stderr
    broken = _broken(output)
    assert proc.returncode == 0 and broken == [], (
        f"broken import contracts: {broken or '(lint-imports failed)'}\n"
        + (output.split("Broken contracts", 1)[-1] if broken else output)
    )
    assert re.search(r"Contracts: 6 kept, 0 broken\.", output), output


def test_a_broken_contract_is_named(tmp_path: Path) -> None:
    """The real contracts on a copy of the packages, with one upward import (the raw-file storage
    imports the command line's errors) and one cycle (the database engine imports the migrations
    runner, which imports it): lint-imports exits 1 and names the two contracts, and only those."""
    for package in PACKAGES:
        for source in (ROOT / package).rglob("*.py"):
            target = tmp_path / source.relative_to(ROOT)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(source.read_bytes())
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    with (tmp_path / "service" / "store" / "storage.py").open("a") as fh:
        fh.write("\nimport service.cli.errors  # noqa: E402\n")
    with (tmp_path / "service" / "store" / "db.py").open("a") as fh:
        fh.write("\nfrom service.store import migrate  # noqa: E402\n")
    proc = _run(tmp_path, env={"PYTHONPATH": str(tmp_path)})
    output = proc.stdout + proc.stderr
    assert proc.returncode == 1, output
    assert sorted(_broken(output)) == [
        "service: cli -> api -> pipeline -> fleet -> settings -> integrations -> store | plots",
        "service: no import cycles between the modules of any package",
    ], output
    assert "service.store is not allowed to import service.cli" in output, output
    assert "- .migrate -> .db" in output or "- .db -> .migrate" in output, output


def test_every_package_of_the_service_says_what_it_holds_and_may_import() -> None:
    """Each package's ``__init__.py`` opens with a docstring of two lines that says what it
    holds and what it may import."""
    unsaid = []
    for init in sorted((ROOT / "service").rglob("__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
        first = doc.split("\n\n", 1)[0].splitlines()
        if len(first) != 2 or "import" not in " ".join(first):
            unsaid.append(init.relative_to(ROOT).as_posix())
    assert unsaid == [], f"no two-line docstring saying what it holds and may import: {unsaid}"
