"""The operator page in headless Chromium (Debian's, driven by Playwright): load it, start a trial,
see the live thrust plot grow, press the e-stop, see the job end ``stopped``."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from playwright.sync_api import sync_playwright

from tests.service.conftest import TOKEN, Service

CHROMIUM = Path("/usr/bin/chromium")
#: as the machine's notes say: without the background-networking flags a closed network refuses
#: Chromium's own connections, many at a time
FLAGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = pytest.mark.slow


def test_the_page_starts_a_trial_plots_it_live_and_stops_it(service: Service, tmp_path) -> None:
    assert CHROMIUM.is_file() or shutil.which("chromium"), "Debian's chromium is missing: make test installs it"
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(service.url + "/")
            page.wait_for_selector("#link.ok")  # the live stream is connected
            assert "backend sim" in page.text_content("#backend")
            page.fill("#token", TOKEN)
            page.dispatch_event("#token", "change")
            page.fill("#trial-form input[name=hover_s]", "40")
            page.click("#start-trial")
            page.wait_for_function("document.querySelector('#message').textContent.startsWith('trial started')")
            job_id = int(page.text_content("#message").split("job ")[1])
            # the live plot grows: thrust samples arrive (20 Hz) and keep arriving
            page.wait_for_function("Number(document.querySelector('#thrust-plot').dataset.points) > 40")
            first = int(page.get_attribute("#thrust-plot", "data-points"))
            page.wait_for_function(
                f"Number(document.querySelector('#thrust-plot').dataset.points) > {first + 20}", timeout=20000
            )
            assert int(page.get_attribute("#theta-plot", "data-points")) > first
            page.wait_for_selector(f"#jobs tr[data-job='{job_id}'][data-status=running]")
            page.screenshot(path=str(tmp_path / "page.png"))
            # a page opened mid-flight starts with the flight's recent past, not empty charts: its
            # first message holds the last 20 s, so within a second it has far more than 20 Hz gives
            late = browser.new_page(viewport={"width": 1280, "height": 1000})
            late.goto(service.url + "/")
            late.wait_for_selector("#link.ok")
            late.wait_for_function("Number(document.querySelector('#thrust-plot').dataset.points) > 60", timeout=1500)
            late.close()
            page.click("#estop")
            page.wait_for_function("document.querySelector('#message').textContent.startsWith('E-STOP')")
            assert f"landing (job {job_id})" in page.text_content("#message")
            page.wait_for_selector(f"#jobs tr[data-job='{job_id}'][data-status=stopped]", timeout=60000)
            assert errors == []
        finally:
            browser.close()
    assert service.wait_job(job_id)["result"]["landed"] is True
