"""Take the README's screenshot of a dashboard: ``bench replay --web`` in headless Chromium.

::

    .venv/bin/pip install 'playwright>=1.40,<2'     # the Python package only: the browser is Debian's
    apt-get install -y chromium
    .venv/bin/python scripts/dashboard_screenshot.py recordings/grasp_drop.mcap -o docs/flight-dashboard.png --at 26
    .venv/bin/python scripts/dashboard_screenshot.py recordings/stand_sweep.mcap -o docs/stand-dashboard.png
    .venv/bin/python scripts/dashboard_screenshot.py --live "grasp" -o docs/live-view.png --settle 30

Serves the recording(s) with ``bench replay REC... --web`` on a free port, opens the web viewer in
headless Chromium (WebGL through SwiftShader, no network beyond localhost), waits for the views
to draw, puts the time cursor at ``--at`` seconds of sample time and saves a PNG. With ``--live
TRIAL``, flies ``bench trial TRIAL --live web`` instead and takes the page ``--settle`` seconds into
the flight (the viewer follows the newest data). A one-time artifact: CI does not run it.
"""

from __future__ import annotations

import argparse
import contextlib
import shlex
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from playwright.sync_api import Page, sync_playwright

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-renderer-backgrounding",
    "--disable-background-timer-throttling",
    "--disable-backgrounding-occluded-windows",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def served_url(server: subprocess.Popen[str]) -> str:
    """The page URL ``bench replay --web`` prints: "serving ... at URL (Ctrl-C to stop)"."""
    assert server.stdout is not None
    for line in server.stdout:
        if line.startswith("serving "):
            return line.split(" at ", 1)[1].split()[0]
    raise RuntimeError(f"bench replay --web stopped (status {server.wait()}) without serving")


def live_url(flight: subprocess.Popen[str]) -> str:
    """The page URL ``bench trial ... --live web`` prints on stderr: "live view at URL"."""
    assert flight.stderr is not None
    for line in flight.stderr:
        if line.startswith("live view at "):
            return line.split(" at ", 1)[1].split()[0]
    raise RuntimeError(f"bench trial --live web stopped (status {flight.wait()}) without serving")


def wait_for_port(port: int, deadline_s: float) -> None:
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=0.5):
            return
        time.sleep(0.2)
    raise TimeoutError(f"nothing listens on port {port} after {deadline_s} s")


def set_time_cursor(page: Page, at_s: float, width: int, height: int) -> None:
    """Type the time into the current-time field of the (collapsed) time panel.

    A blueprint cannot place the time cursor, and the viewer draws on a canvas (no DOM to find the
    field in): the field sits at the right end of the bottom bar, which is where this clicks.
    """
    page.mouse.dblclick(width - 129, height - 14)
    page.keyboard.press("Control+a")
    page.keyboard.type(f"+{at_s}s")
    page.keyboard.press("Enter")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", type=Path, nargs="*", help="one recording, or two to compare")
    parser.add_argument("--live", default=None, help="instead: fly `bench trial LIVE --live web` (e.g. grasp)")
    parser.add_argument("-o", "--png", type=Path, required=True)
    parser.add_argument("--align", default=None, help="bench replay's --align")
    parser.add_argument("--at", type=float, default=None, help="time cursor, seconds of sample_time")
    parser.add_argument("--size", default="1800x1100", help="window size WxH")
    parser.add_argument("--settle", type=float, default=25.0, help="seconds to let the viewer load and draw")
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    web_port = free_port()
    bench = Path(sys.executable).with_name("bench")
    serve = [str(bench), "replay", *map(str, args.recordings), "--web", "--web-port", str(web_port)]
    if args.align:
        serve += ["--align", args.align]
    out = Path(tempfile.mkdtemp(prefix="bench-live-")) / "live.mcap"
    if args.live:  # this checkout's bench, not the one installed
        serve = [sys.executable, "-m", "bench.cli", "trial", *shlex.split(args.live), "--record", str(out)]
        serve += ["--live", "web", "--live-port", str(web_port)]
    server = subprocess.Popen(
        serve, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE if args.live else None, text=True
    )
    try:
        url = live_url(server) if args.live else served_url(server)
        for pipe in (server.stdout, server.stderr) if args.live else ():  # drained, or the flight would block
            threading.Thread(target=pipe.read, daemon=True).start()
        wait_for_port(web_port, 60.0)
        with tempfile.TemporaryDirectory() as profile, sync_playwright() as p:
            browser = p.chromium.launch_persistent_context(
                profile,
                executable_path=CHROMIUM,
                headless=True,
                args=CHROMIUM_ARGS,
                viewport={"width": width, "height": height},
            )
            page = browser.new_page()
            page.goto(url)
            time.sleep(args.settle)
            if args.at is not None:
                set_time_cursor(page, args.at, width, height)
                time.sleep(3.0)
            args.png.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(args.png))
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=10)
    print(args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
