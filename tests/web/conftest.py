"""Headless Chromium (Debian's, through chromium-driver) for the page's browser tests.

Selenium calls block, and the simulated cell runs on the test's event loop: every call to
the browser goes through ``Browser`` in a thread, so the cell's servers keep answering.
The tests skip, saying why, where Chromium, its driver or Selenium is missing.
"""

from __future__ import annotations

import asyncio
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
ATTACKER_DOMAIN = "attacker.example"
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
    "--window-size=1366,768",
    # Another site's names, resolved to loopback: the pages of tests/web/test_other_sites*
    # (an attacker's site, and one after a DNS rebinding) without a DNS server.
    f"--host-resolver-rules=MAP *.{ATTACKER_DOMAIN} 127.0.0.1",
)


class Browser:
    """One Chromium, driven from async tests (each call in a thread)."""

    def __init__(self, driver: Any) -> None:
        self.driver = driver

    async def open(self, url: str) -> None:
        """Load ``url``."""
        await asyncio.to_thread(self.driver.get, url)

    async def js(self, script: str, *args: object) -> Any:
        """The value of ``script`` run in the page."""
        return await asyncio.to_thread(self.driver.execute_script, script, *args)

    async def until(self, script: str, *args: object, within: float, what: str) -> Any:
        """Poll ``script`` until it returns something truthy; its value."""
        deadline = time.monotonic() + within
        value = None
        while time.monotonic() < deadline:
            value = await self.js(script, *args)
            if value:
                return value
            await asyncio.sleep(0.05)
        raise AssertionError(f"the page did not show {what} within {within} s (last: {value!r})")

    async def click(self, css: str) -> None:
        """Click the element ``css`` finds (found again if the page redrew it meanwhile)."""

        def click() -> None:
            from selenium.common.exceptions import StaleElementReferenceException
            from selenium.webdriver.common.by import By

            for _ in range(20):
                try:
                    self.driver.find_element(By.CSS_SELECTOR, css).click()
                    return
                except StaleElementReferenceException:
                    time.sleep(0.05)
            raise AssertionError(f"{css} kept being redrawn")

        await asyncio.to_thread(click)

    async def in_frame(self, frame: str, script: str) -> Any:
        """The value of ``script`` run in the frame named or with id ``frame``."""

        def run() -> Any:
            self.driver.switch_to.frame(frame)
            try:
                return self.driver.execute_script(script)
            finally:
                self.driver.switch_to.default_content()

        return await asyncio.to_thread(run)

    async def screenshot(self, path: Path) -> None:
        """Save what the page shows now as a PNG."""
        await asyncio.to_thread(self.driver.save_screenshot, str(path))


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    """A headless Chromium at 1366x768 (skips when Chromium or its driver is missing)."""
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("headless Chromium is not installed (apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in FLAGS:
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=options)
    try:
        yield Browser(driver)
    finally:
        driver.quit()
