"""The Rerun web viewer checked in a real browser: ``run --rerun serve`` opened in Chromium.

A short grid run is served as the README says (``epuck-swarm run ... --rerun serve``); the
test opens the page the command prints in headless Chromium, driven by Selenium through the
system's chromedriver, and checks that

- the viewer page loads (its script, its WebAssembly and its canvas),
- the browser connects to the run's data stream (a gRPC-web ``ReadMessages`` call to the
  served port that answers 200 and delivers the recording's bytes), and
- where WebGL can render here (software rendering is enough), the arena is drawn: the P and
  NP item colours of the recording appear on the screenshot.

The screenshot and what was found are saved as test artifacts (``test-artifacts/`` or
``$EPUCK_TEST_ARTIFACTS``). Where WebGL cannot render, the test says so and checks the
connection only. A missing browser, driver or package skips the test with the command that
installs it, and fails it under ``EPUCK_SWARM_REQUIRE_ALL=1`` (``tests/helpers.require``):
``.ci/run`` sets that and installs them all (Debian's ``chromium`` and ``chromium-driver``,
the ``test`` and ``viz`` extras), so CI always checks the web viewer.
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from epuck_swarm.contract import Kind
from epuck_swarm.viz.scene import KIND_COLORS, WEB_PORT
from tests.helpers import require

#: A real browser on a served run: the slow lane (python -m pytest -m 'not slow' skips it).
pytestmark = pytest.mark.slow

CHROMIUM = Path(os.environ.get("EPUCK_CHROMIUM", "/usr/bin/chromium"))
CHROMEDRIVER = Path(os.environ.get("EPUCK_CHROMEDRIVER", "/usr/bin/chromedriver"))
ARTIFACTS = Path(
    os.environ.get("EPUCK_TEST_ARTIFACTS", Path(__file__).resolve().parents[1] / "test-artifacts")
)
#: rerun's default gRPC port, which ``serve`` uses.
GRPC_PORT = 9876
#: Headless Chromium on a machine with no GPU, no display and no network: no sandbox (root),
#: software WebGL allowed for this trusted local page, nothing fetched in the background.
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-dev-shm-usage",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=800,500",
)
#: Seconds to wait for: the run to be served, the page to load, data and a drawn arena.
SERVE_TIMEOUT, LOAD_TIMEOUT, DATA_TIMEOUT, DRAW_TIMEOUT = 120, 60, 90, 150
#: The recording of the run below is about 140 kB; a stream that only opened sends far less.
MIN_STREAM_BYTES = 20_000
#: Screenshot pixels near an item colour (the viewer shades its discs) that show the items.
COLOR_TOLERANCE, MIN_ITEM_PIXELS = 40, 300


def _require():
    require("chromium", CHROMIUM)
    require("chromedriver", CHROMEDRIVER)
    require("selenium")
    require("rerun")


def _port_taken(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _default_sigint() -> None:
    # A background shell ignores SIGINT and children inherit that: restore Ctrl-C.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Served:
    """``epuck-swarm run --rerun serve`` in a child process, with its stderr read by a thread."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "epuck_swarm", "run", *args, "--rerun", "serve"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            preexec_fn=_default_sigint,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.err: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.err.append(line)
            self.lines.put(line)

    def url(self, timeout: float) -> str:
        """The page the command tells its user to open."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                if self.proc.poll() is not None:
                    break
                continue
            m = re.search(r"web viewer at (\S+)", line)
            if m:
                return m.group(1)
        pytest.fail(
            f"no viewer URL from the served run (exit {self.proc.poll()}): "
            f"{''.join(self.err)[-800:]}"
        )

    def stop(self) -> int:
        """Ctrl-C, as a user stops ``serve``; the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def _browser(profile: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"performance": "ALL", "browser": "ALL"})
    return webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)


class Network:
    """The browser's requests, from Chromium's performance log (DevTools Network events)."""

    def __init__(self, driver):
        self.driver = driver
        self.requests: dict[str, dict] = {}

    def poll(self) -> None:
        for entry in self.driver.get_log("performance"):
            msg = json.loads(entry["message"])["message"]
            p, method = msg.get("params", {}), msg.get("method", "")
            if "requestId" not in p:
                continue
            r = self.requests.setdefault(p["requestId"], {"url": "", "bytes": 0})
            if method == "Network.requestWillBeSent":
                r["url"] = p["request"]["url"]
            elif method == "Network.responseReceived":
                r["status"] = p["response"]["status"]
                r["url"] = r["url"] or p["response"]["url"]
            elif method == "Network.dataReceived":
                r["bytes"] += p.get("dataLength", 0)
            elif method == "Network.loadingFailed":
                r["failed"] = p.get("errorText")

    def to(self, port: int, path: str = "") -> list[dict]:
        return [
            r
            for r in self.requests.values()
            if re.match(rf"https?://(127\.0\.0\.1|localhost):{port}/", r["url"])
            and path in r["url"]
        ]


def _wait(cond, timeout: float, every: float = 0.5):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = cond()
        if value:
            return value
        time.sleep(every)
    return cond()


def _item_pixels(png: bytes) -> dict[str, int]:
    """Screenshot pixels near each item colour."""
    import io

    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32)
    out = {}
    for kind in (Kind.P, Kind.NP):
        d = np.abs(rgb - np.asarray(KIND_COLORS[kind])).max(axis=-1)
        out[kind.name] = int((d <= COLOR_TOLERANCE).sum())
    return out


WEBGL = """
const c = document.createElement('canvas');
const gl = c.getContext('webgl2') || c.getContext('webgl');
if (!gl) return {webgl: false, renderer: null};
const info = gl.getExtension('WEBGL_debug_renderer_info');
return {webgl: true, renderer: info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : null};
"""


def test_web_viewer_loads_and_streams_the_run(tmp_path):
    _require()
    for port in (WEB_PORT, GRPC_PORT):
        if _port_taken(port):
            pytest.fail(f"port {port} is taken: another server would answer for the run's")
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    found: dict = {"seconds": {}}
    t0 = time.monotonic()

    def lap(name):
        found["seconds"][name] = round(time.monotonic() - t0, 1)

    served = Served("--backend", "grid", "--size", "20", "--steps", "30", "--seed", "3", "--quiet")
    driver = None
    try:
        # The browser starts while the run runs: both take seconds.
        driver = _browser(tempfile.mkdtemp(prefix="chromium-", dir=tmp_path))
        driver.set_page_load_timeout(LOAD_TIMEOUT)
        # Selenium's default of 30 s for a script: the WebGL probe on a software renderer
        # (SwiftShader) took longer than that on a loaded 2-core machine.
        driver.set_script_timeout(DRAW_TIMEOUT)
        net = Network(driver)
        lap("browser")
        url = served.url(SERVE_TIMEOUT)
        found["url"] = url
        lap("served")
        assert url.startswith(f"http://localhost:{WEB_PORT}/?url=")
        driver.get(url)
        assert driver.title == "Rerun Viewer"
        canvas = _wait(
            lambda: driver.execute_script(
                "return document.readyState === 'complete' && !!document.querySelector('canvas')"
            ),
            LOAD_TIMEOUT,
        )
        assert canvas, "the viewer page has no canvas"
        lap("page")

        def streamed():
            net.poll()
            calls = net.to(GRPC_PORT, "ReadMessages")
            return sum(r["bytes"] for r in calls if r.get("status") == 200) >= MIN_STREAM_BYTES

        connected = _wait(streamed, DATA_TIMEOUT)
        lap("stream")
        page = net.to(WEB_PORT)
        found["page"] = {r["url"].rsplit("/", 1)[-1][:40]: r.get("status") for r in page}
        found["stream"] = net.to(GRPC_PORT)
        assert any(r["url"].endswith(".wasm") and r.get("status") == 200 for r in page)
        assert connected, f"no data stream from the run: {found['stream']}"

        found.update(driver.execute_script(WEBGL))
        if found["webgl"]:
            trace = found.setdefault("trace", [])

            def arena():
                px = _item_pixels(driver.get_screenshot_as_png())
                trace.append((round(time.monotonic() - t0, 1), px))
                return min(px.values()) >= MIN_ITEM_PIXELS

            drawn = _wait(arena, DRAW_TIMEOUT, every=1.0)
            lap("drawn")
            shot = driver.get_screenshot_as_png()
            found["item_pixels"] = _item_pixels(shot)
            (ARTIFACTS / "web_viewer.png").write_bytes(shot)
            assert drawn, f"WebGL works but the arena was not drawn: {found['item_pixels']}"
        else:
            (ARTIFACTS / "web_viewer.png").write_bytes(driver.get_screenshot_as_png())
            warnings.warn(
                "WebGL cannot render in this browser: the web viewer's page and "
                "its data stream were checked, not the drawing",
                stacklevel=1,
            )
    finally:
        (ARTIFACTS / "web_viewer.json").write_text(json.dumps(found, indent=1, default=str))
        if driver is not None:
            driver.quit()
        code = served.stop()
    assert code == 0, f"serve did not stop cleanly on Ctrl-C: {''.join(served.err)[-800:]}"
    print(
        f"web viewer: WebGL {found.get('renderer') or found.get('webgl')}; "
        f"{sum(r['bytes'] for r in found['stream'])} bytes streamed; "
        f"screenshot {ARTIFACTS / 'web_viewer.png'}"
    )
