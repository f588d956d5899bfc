"""Headless Chromium for the browser tests: Debian's ``chromium`` (installed by ``.ci/run``) or
the one ``SCALEWATCH_CHROMIUM`` names, driven by Playwright for Python (no browser downloaded).
Without one the tests skip and say why (a failure in CI)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest


def chromium_path() -> str | None:
    """Debian's Chromium (or the one SCALEWATCH_CHROMIUM names), if there is one."""
    named = os.environ.get("SCALEWATCH_CHROMIUM")
    if named:
        return named if Path(named).is_file() else None
    for candidate in ("/usr/bin/chromium", "/usr/bin/chromium-browser"):
        if Path(candidate).is_file():
            return candidate
    return shutil.which("chromium")


@contextmanager
def launched_chromium() -> Iterator[Any]:
    """A headless Chromium (a Playwright ``Browser``), or a skip that says what is missing."""
    path = chromium_path()
    if path is None:
        pytest.skip(
            "no Chromium: install Debian's chromium (apt-get install chromium; .ci/run does) "
            "or name one in SCALEWATCH_CHROMIUM"
        )
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        pytest.skip(f"Playwright for Python is not installed (pip install -e '.[dev]'): {exc}")
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=path,
            headless=True,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--no-first-run",
            ],
        )
        try:
            yield browser
        finally:
            browser.close()
