"""The documentation agrees with the tree: every relative link resolves, the README's command
table names exactly the commands of ``scalewatch --help``, and every migration is listed in
docs/configuration.md."""

from __future__ import annotations

import ast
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


# -- module paths: the package map of docs/development.md, and every page's service modules

TOP_LEVEL = {p.name for p in ROOT.iterdir()}
SERVICE_PATH = re.compile(r"(?<![\w/.<-])service(?:/[\w.-]+)+/?")
SERVICE_DOTTED = re.compile(r"(?<![\w/.-])service(?:\.[A-Za-z_]\w*)+")
CODE_SPAN = re.compile(r"`([^`\s]+)`")


def _defines(module: Path, name: str) -> bool:
    """Whether a module's top level defines or imports ``name``."""
    tree = ast.parse(module.read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            found = {node.name}
        elif isinstance(node, ast.Assign):
            found = {t.id for t in node.targets if isinstance(t, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            found = {node.target.id}
        elif isinstance(node, ast.Import | ast.ImportFrom):
            found = {(a.asname or a.name).split(".")[0] for a in node.names}
        else:
            continue
        if name in found:
            return True
    return False


def _module_file(parts: list[str]) -> Path | None:
    base = ROOT.joinpath(*parts)
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _dotted_exists(dotted: str) -> bool:
    """``a.b.c`` names a module, or a module and a name defined at its top level (``.attr``
    after that is not followed)."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        module = _module_file(parts[:cut])
        if module is not None:
            return cut == len(parts) or _defines(module, parts[cut])
    return False


def _path_exists(path: str) -> bool:
    return (ROOT / path.rstrip(".")).exists()


def _missing_service_modules(text: str) -> list[str]:
    paths = [p for p in SERVICE_PATH.findall(text) if not _path_exists(p)]
    dotted = [d for d in SERVICE_DOTTED.findall(text) if not _dotted_exists(d)]
    return sorted(set(paths + dotted))


def test_every_path_in_the_package_map_exists() -> None:
    """docs/development.md's map (its Layout section) names only paths and modules that are
    there: every `path/` of the repository and every `service.…`, `detector.…` or
    `simulator.…` module in a code span."""
    text = (ROOT / "docs" / "development.md").read_text(encoding="utf-8")
    layout = text.split("## Layout", 1)[1].split("\n## ", 1)[0]
    missing = []
    for token in CODE_SPAN.findall(layout):
        if "/" in token and token.split("/", 1)[0] in TOP_LEVEL:
            if not _path_exists(token):
                missing.append(token)
        elif re.fullmatch(r"(service|detector|simulator)(\.\w+)+", token):
            if not _dotted_exists(token):
                missing.append(token)
    assert "service/pipeline/jobs.py" in layout, "the map names the service's modules"
    assert missing == [], f"docs/development.md's map names what is not in the tree: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_every_service_module_a_page_names_exists(page: Path) -> None:
    """A page that names a service module (``service/…/x.py`` or ``service.x.y``) names one that
    is there, and a name it gives in one (``service.x.y.name``) is defined in it."""
    missing = _missing_service_modules(page.read_text(encoding="utf-8"))
    assert missing == [], f"{page.relative_to(ROOT)} names service modules that are gone: {missing}"


def test_a_moved_module_is_found_missing() -> None:
    """The check above fails on the old, flat paths of the service."""
    stale = "see `service/jobs.py`, service.assessor.warm_up and service.store.db.no_such_name"
    assert _missing_service_modules(stale) == [
        "service.assessor.warm_up",
        "service.store.db.no_such_name",
        "service/jobs.py",
    ]
