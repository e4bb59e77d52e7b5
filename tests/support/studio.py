"""Helpers for the studio's tests: `robotd studio` as a process, a
websocket client that speaks viser's own wire format (viser's message classes, msgspec and
zstandard, as viser's browser client does), headless Chromium (and clicking a panel button in
it), and the token in a studio's address."""

from __future__ import annotations

import dataclasses
import io
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import numpy as np
import pytest

from tests.support.daemon import HANG
from tests.support.paths import ROOT

WINDOW = os.environ.get("ROBOTD_TEST_WINDOW", "800,560")  # software WebGL draws every pixel
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
ADDRESS = re.compile(r"robotd studio: (http://\S+)")


def token_of(url: str) -> str:
    """The token in a studio's printed address."""
    return parse_qs(urlsplit(url).query)["token"][0]


def bare(url: str) -> str:
    """A studio's address without its token."""
    p = urlsplit(url)
    return f"{p.scheme}://{p.netloc}"


def attached(sock: str | Path, *, control: bool = True, config: str | None = None):
    """`robotd studio --attach SOCKET` as a source, in control (the tests that drive the
    daemon through a studio in-process) unless `control=False`."""
    from robotd.studio.attach import Attached

    return Attached(str(sock), config, control=control)


# --- robotd studio as a process ---------------------------------------------------------------
class StudioProcess:
    """`robotd studio ARGS…` until it prints its address (`url`, with the token)."""

    def __init__(self, *args: str, env: dict[str, str] | None = None, cwd: Path = ROOT):
        self.out_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"studio-{os.getpid()}-" \
            f"{time.monotonic_ns()}.out"
        self._out = open(self.out_path, "w+")  # noqa: SIM115
        self.proc = subprocess.Popen([sys.executable, "-m", "robotd", "studio", *args],
                                     stdout=self._out, stderr=subprocess.STDOUT, text=True,
                                     cwd=cwd, env=env)
        t0 = time.monotonic()
        self.url = ""
        while time.monotonic() - t0 < HANG:
            m = ADDRESS.search(self.output())
            if m:
                self.url = m.group(1)
                break
            assert self.proc.poll() is None, self.output()
            time.sleep(0.1)
        assert self.url, self.output()
        self.token = token_of(self.url)
        self.address = bare(self.url)

    def output(self) -> str:
        self._out.flush()
        return self.out_path.read_text()

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=HANG)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
            self._out.close()
            self.out_path.unlink(missing_ok=True)


# --- viser's wire format ----------------------------------------------------------------------
def viser_subprotocol() -> str:
    import viser

    return f"viser-v{viser.__version__}"


def encode(message: object) -> bytes:
    """A viser client → server message as viser's browser client sends it (msgpack of its
    fields and its type's name); viser's own `Message.deserialize` reads it."""
    import msgspec

    return msgspec.msgpack.encode({"type": type(message).__name__,
                                   **dataclasses.asdict(message)})


def decode(frame: bytes) -> list[dict]:
    """The messages of one server → client frame (viser's layout: sizes, zstd msgpack)."""
    import msgspec
    import zstandard

    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed],
                                                    max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def ws_connect(address: str, *, token: str | None = None, origin: str | None = None,
               headers: dict[str, str] | None = None):
    """A websocket to a studio as a client would open it (`token` in the address)."""
    from websockets.sync.client import connect

    uri = address.replace("http://", "ws://") + "/" + (f"?token={token}" if token else "")
    return connect(uri, origin=origin, additional_headers=headers,
                   subprotocols=[viser_subprotocol()], open_timeout=HANG, max_size=None)


def camera_message():
    """What a browser sends first (viser counts a client connected after it)."""
    from viser import _messages

    return _messages.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(1.0, -1.0, 0.6), fov=1.0, near=0.01, far=100.0,
        image_height=600, image_width=800, look_at=(0.0, 0.0, 0.2), up_direction=(0, 0, 1))


def receive(ws, until, timeout: float = HANG) -> list[dict]:
    """Messages from `ws` until `until(messages so far)` holds."""
    got: list[dict] = []
    t0 = time.monotonic()
    while not until(got):
        left = timeout - (time.monotonic() - t0)
        assert left > 0, f"not received in {timeout} s: {[m.get('type') for m in got][-20:]}"
        try:
            frame = ws.recv(timeout=min(left, 1.0))
        except TimeoutError:
            continue
        got += decode(frame)
    return got


# --- headless Chromium ------------------------------------------------------------------------
def browser():
    """Debian's chromium, headless, software WebGL (skipped where it is not installed)."""
    if CHROMIUM is None or DRIVER is None:
        pytest.skip("chromium and chromedriver are not installed "
                    "(apt-get install -y chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage",
              "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--window-size=" + WINDOW):
        opts.add_argument(a)
    driver = webdriver.Chrome(options=opts, service=Service(DRIVER))
    driver.set_page_load_timeout(HANG)
    return driver


def leave(driver) -> None:
    """The page left for a blank one (its websockets close as when the browser quits), the
    window at its size again and every cookie cleared: the browser as a fresh one finds it."""
    patiently(lambda: driver.get("about:blank"))
    driver.set_window_size(*map(int, WINDOW.split(",")))
    driver.execute_cdp_cmd("Network.clearBrowserCookies", {})
    driver.execute_cdp_cmd("Network.clearBrowserCache", {})


def patiently(call, timeout: float = 3 * HANG):
    """`call()`, again while chromedriver times out waiting for a renderer that software WebGL
    on a loaded machine keeps busy (its own 10 s limit, not a hang)."""
    from selenium.common.exceptions import TimeoutException

    t0 = time.monotonic()
    while True:
        try:
            return call()
        except TimeoutException:
            if time.monotonic() - t0 > timeout:
                raise


def click(driver, label: str, timeout: float = HANG) -> None:
    """Click the page's button labelled `label` once it is there and clickable."""
    t0 = time.monotonic()
    while True:
        for b in patiently(lambda: driver.find_elements(
                "xpath", f"//button[normalize-space(.)='{label}']")):
            try:
                if b.is_displayed() and b.is_enabled():
                    b.click()
                    return
            except Exception:  # noqa: BLE001 - re-rendered meanwhile: look again
                pass
        assert time.monotonic() - t0 < timeout, f"no button {label!r}"
        time.sleep(0.2)


def screenshot(driver) -> np.ndarray:
    from PIL import Image

    png = patiently(driver.get_screenshot_as_png)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def scene_region(img: np.ndarray) -> np.ndarray:
    """The left part of the page (the 3-D view; the panel is on the right)."""
    return img[:, : int(0.6 * img.shape[1])]


def wait_for_figure(driver, timeout: float = 3 * HANG) -> np.ndarray:
    """The scene region once the canvas shows a drawn scene (not blank)."""
    t0 = time.monotonic()
    img = None
    while time.monotonic() - t0 < timeout:
        if patiently(lambda: driver.find_elements("tag name", "canvas")):
            img = scene_region(screenshot(driver))
            if img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50:
                return img
        time.sleep(0.5)
    raise AssertionError("the page never showed the figure")
