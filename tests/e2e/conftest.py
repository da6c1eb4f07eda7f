"""Browser fixtures: real Chromium (/usr/bin/chromium) through Playwright, logged in once.

The servers come from tests/conftest.py (`live_server`, `demo_credentials`). To drive an
already running `gausslab demo` instead, set GAUSSLAB_E2E_BASE_URL (e.g.
http://127.0.0.1:8000); the demo user is then used.

The app keeps its bearer token in sessionStorage, which Playwright's storage_state does not
carry; so the session logs in once through the login page, and each test's context gets
the token put back into sessionStorage by an init script.
"""

import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from playwright.sync_api import Browser, BrowserContext, Page, expect, sync_playwright

CHROMIUM = os.environ.get("GAUSSLAB_E2E_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
TOKEN_KEY = "gausslab.token"  # frontend/src/auth/session.ts

if os.environ.get("GAUSSLAB_E2E_BASE_URL"):

    @pytest.fixture(scope="session")
    def live_server() -> str:
        return os.environ["GAUSSLAB_E2E_BASE_URL"].rstrip("/")

    @pytest.fixture(scope="session")
    def demo_credentials() -> tuple[str, str]:
        from gausslab.seed import DEMO_EMAIL, DEMO_PASSWORD

        return DEMO_EMAIL, DEMO_PASSWORD


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"Chromium is not installed at {CHROMIUM}")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True
        )
        yield browser
        browser.close()


def new_context(browser: Browser, base_url: str) -> BrowserContext:
    context = browser.new_context(base_url=base_url, accept_downloads=True, locale="en-GB",
                                  timezone_id="Europe/Berlin", viewport={"width": 1280, "height": 900})
    context.set_default_timeout(15_000)
    return context


def log_in(page: Page, email: str, password: str) -> None:
    page.goto("/login")
    page.get_by_label("Email").fill(email)
    page.get_by_label("Password").fill(password)
    page.get_by_role("button", name="Log in").click()


@pytest.fixture(scope="session")
def bearer_token(browser, live_server, demo_credentials) -> str:
    """Log in once, through the login page, and keep the token the app stored."""
    context = new_context(browser, live_server)
    page = context.new_page()
    log_in(page, *demo_credentials)
    expect(page.get_by_role("heading", name="Coil systems", level=1)).to_be_visible()
    token = page.evaluate("key => sessionStorage.getItem(key)", TOKEN_KEY)
    context.close()
    assert token, "the app kept no token after logging in"
    return token


@pytest.fixture
def anonymous_page(browser, live_server) -> Iterator[Page]:
    context = new_context(browser, live_server)
    yield context.new_page()
    context.close()


@pytest.fixture
def page(browser, live_server, bearer_token) -> Iterator[Page]:
    """A page of a fresh context that is logged in as the demo user."""
    context = new_context(browser, live_server)
    context.add_init_script(
        f"if (!sessionStorage.getItem({TOKEN_KEY!r}))"
        f" sessionStorage.setItem({TOKEN_KEY!r}, {bearer_token!r});"
    )
    yield context.new_page()
    context.close()


@pytest.fixture
def page_as(browser, live_server) -> Iterator[Callable[[str], tuple[Page, str]]]:
    """Log a new user of a role in through the login page, in a context of its own (a second
    person beside the demo technician): ``page, email = page_as("reviewer")``."""
    from tests.helpers import make_user

    contexts: list[BrowserContext] = []

    def open_page(role: str) -> tuple[Page, str]:
        email, password = make_user(role)
        context = new_context(browser, live_server)
        contexts.append(context)
        page = context.new_page()
        log_in(page, email, password)
        expect(page.get_by_role("heading", name="Coil systems", level=1)).to_be_visible()
        return page, email

    yield open_page
    for context in contexts:
        context.close()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    """A failing browser test leaves a screenshot and the page's text for diagnosis."""
    report = yield
    page = item.funcargs.get("page") or item.funcargs.get("anonymous_page")
    if report.failed and call.when == "call" and page is not None and not page.is_closed():
        shot = Path(tempfile.gettempdir()) / f"gausslab-e2e-{item.name}.png"
        try:
            page.screenshot(path=shot, full_page=True)
            text = page.inner_text("body")[:4000]
            report.sections.append(("browser", f"url {page.url}\nscreenshot {shot}\n{text}"))
        except Exception as exc:  # noqa: BLE001 - diagnosis must not hide the failure
            report.sections.append(("browser", f"no screenshot: {exc}"))
    return report
