"""The documentation agrees with the tree: every relative link resolves, the README's command
table names exactly the commands of ``scalewatch --help``, and every migration is listed in
docs/configuration.md."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def _relative_links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    links = [a or b for a, b in LINK.findall(text)]
    return [t for t in links if not re.match(r"[a-z][a-z0-9+.-]*:", t) and not t.startswith("#")]


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_every_relative_link_resolves(page: Path) -> None:
    broken = [
        target
        for target in _relative_links(page)
        if not (page.parent / target.split("#", 1)[0]).exists()
    ]
    assert broken == [], f"{page.relative_to(ROOT)} links to missing files: {broken}"


def _help_commands() -> set[str]:
    proc = subprocess.run(
        [sys.executable, "-m", "service.cli", "--help"],
        cwd=ROOT, capture_output=True, text=True, timeout=120, check=True,
    )  # fmt: skip
    listed = proc.stdout.split("positional arguments:", 1)[1].split("options:", 1)[0]
    return set(re.findall(r"^    (\w[\w-]*)", listed, flags=re.M))


def test_the_readme_command_table_is_the_cli() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    table = readme.split("## The commands", 1)[1].split("\n## ", 1)[0]
    documented = set(re.findall(r"^\| `scalewatch ([\w-]+)", table, flags=re.M))
    assert documented == _help_commands()


def test_every_migration_is_listed_in_the_configuration_page() -> None:
    text = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    revisions = sorted(
        re.search(r"_(\d{4})_", p.name).group(1)  # type: ignore[union-attr]
        for p in (ROOT / "migrations" / "versions").glob("*.py")
    )
    missing = [r for r in revisions if f"`{r}`" not in text]
    assert revisions and missing == [], f"docs/configuration.md does not list {missing}"
