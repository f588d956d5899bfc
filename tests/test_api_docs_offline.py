"""``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) render on a network without internet: in
headless Chromium, every request that would leave 127.0.0.1 is refused and recorded, and the
pages still show the API's title and its operations (service/api/routes/api_docs.py)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

from tests.browser import launched_chromium
from tests.service_helpers import Server


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data_dir: Path = tmp_path_factory.mktemp("api-docs") / "data"
    running = Server(data_dir, "", {"embedded_worker": False}).start()
    yield running
    running.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with launched_chromium() as launched:
        yield launched


def _offline_page(browser: Any) -> tuple[Any, list[str], list[str]]:
    """A page whose requests off 127.0.0.1 are aborted: the lists of those that reached the
    network layer, and of the server's own files that failed to load. (ReDoc's footer logo on
    its CDN is refused by the pages' Content-Security-Policy before any request is made.)"""
    page = browser.new_page()
    page.set_default_timeout(120_000)  # a loaded 2-core machine builds the spec slowly
    outside: list[str] = []
    failed: list[str] = []

    def only_loopback(route: Any) -> None:
        if urlsplit(route.request.url).hostname == "127.0.0.1":
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort("internetdisconnected")

    page.route("**/*", only_loopback)
    page.on(
        "requestfailed",
        lambda request: (
            urlsplit(request.url).hostname == "127.0.0.1" and failed.append(request.url)
        ),
    )
    return page, outside, failed


def test_swagger_ui_renders_without_internet(server: Server, browser: Any) -> None:
    page, outside, failed = _offline_page(browser)
    page.goto(f"{server.base}/docs")
    page.wait_for_selector(".swagger-ui .info .title")
    assert "Scalewatch" in page.inner_text(".swagger-ui .info .title")
    page.wait_for_selector(".opblock")
    assert page.locator(".opblock").count() >= 20  # every route of /api/v1 is listed
    assert outside == [] and failed == [], (outside, failed)
    page.close()


def test_redoc_renders_without_internet(server: Server, browser: Any) -> None:
    page, outside, failed = _offline_page(browser)
    page.goto(f"{server.base}/redoc")
    page.wait_for_selector("h1")
    assert "Scalewatch" in page.inner_text("h1")
    page.wait_for_selector("[role=menuitem], li[data-item-id]")
    assert page.locator("li[data-item-id]").count() >= 20
    assert outside == [] and failed == [], (outside, failed)
    page.close()
