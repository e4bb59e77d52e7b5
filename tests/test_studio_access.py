"""Who may use a studio, with real processes: `robotd studio` serving, a websocket client (the
`websockets` library, speaking viser's own wire format), plain HTTP (`http.client`), headless
Chromium, and a daemon on the mock bus whose log records every command it is sent.

- without the token, the page and the websocket are refused before anything is exchanged;
  a browser `Origin` or a `Host` that is not the studio's own is refused; with the token (in the
  address, the cookie it sets, or a header) it works;
- Chromium: the address with the token shows the figure, the bare address the refusal page;
- attached without `--control`, nothing the page does reaches the daemon (its command log
  stays empty); with it, a drag moves the daemon's target and teach waits for the confirmation
  in the page.
"""

from __future__ import annotations

import http.client
import json
import os
import socket
import time
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest

pytest.importorskip("viser")

from robotd.core.errors import UserError  # noqa: E402
from robotd.studio.run import StudioArgs, notes  # noqa: E402
from robotd.studio.token import ENV, read_token_file, token_from  # noqa: E402
from tests.conftest import CONFIGS, ROOT, free_port  # noqa: E402
from tests.support.daemon import Rig, quick_config  # noqa: E402
from tests.support.studio import (  # noqa: E402
    HANG,
    StudioProcess,
    camera_message,
    click,
    encode,
    leave,
    patiently,
    receive,
    screenshot,
    wait_for_figure,
    ws_connect,
)

CONFIG = str(CONFIGS / "op3.yaml")
CHOREO = str(CONFIGS / "choreography" / "op3_reach.yaml")


def _light(args: tuple[str, ...] = ()) -> tuple[str, ...]:
    """A standalone studio that leaves the two cores to the test (a slow solver, no ghost)."""
    return (CONFIG, CHOREO, "--port", str(free_port()), "--rate", "50", "--no-ghost", *args)


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    s = StudioProcess(*_light(("--save", str(tmp_path_factory.mktemp("s") / "s.yaml"))))
    yield s
    assert s.stop() == 0


def _get(address: str, path: str, headers: dict[str, str] | None = None):
    """One HTTP GET: (status, headers, body)."""
    u = urlsplit(address)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=HANG)
    try:
        conn.request("GET", path, headers=headers or {})
        r = conn.getresponse()
        return r.status, {k.lower(): v for k, v in r.getheaders()}, r.read()
    finally:
        conn.close()


def _markdown(m: dict) -> str:
    """The text of a panel's markdown message ('' for any other message)."""
    return m["props"].get("_markdown", "") if m["type"] == "GuiMarkdownMessage" else ""


def _refused(exc_info) -> str:
    """A refused handshake's page (asserting it was a 403)."""
    resp = exc_info.value.response
    assert resp.status_code == 403
    return resp.body.decode()


# --- the token --------------------------------------------------------------------------------
def test_token_file_only_its_owner_may_read(tmp_path):
    f = tmp_path / "token"
    f.write_text("a" * 8 + "\n")
    f.chmod(0o600)
    with pytest.raises(UserError, match="not a studio token") as err:
        read_token_file(f)
    assert len(err.value.lines) == 1
    good = "Zx9-" * 8
    f.write_text(good + "\n")
    f.chmod(0o644)
    with pytest.raises(UserError) as err:
        read_token_file(f)
    assert err.value.lines == [f"--token-file {f}: mode 0644 lets group or others at it; "
                               f"allowed: only its owner (chmod 600 {f})"]
    f.chmod(0o600)
    assert read_token_file(f) == good
    link = tmp_path / "link"
    link.symlink_to(f)
    with pytest.raises(UserError, match="not a symbolic link"):
        read_token_file(link)
    with pytest.raises(UserError, match="no such file"):
        read_token_file(tmp_path / "none")
    # the environment, when no file is given; a new random token otherwise
    assert token_from(None, {ENV: good}) == (good, f"from {ENV}")
    assert token_from(str(f), {ENV: "other" * 5})[0] == good
    a, b = token_from(None, {})[0], token_from(None, {})[0]
    assert a != b and len(a) >= 40


def test_token_file_refused_in_one_line_by_the_cli(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "token"
    f.write_text("Zx9-" * 8)
    f.chmod(0o640)
    proc = subprocess.run([sys.executable, "-m", "robotd", "studio", CONFIG, "--token-file",
                           str(f), "--port", str(free_port())], capture_output=True, text=True,
                          timeout=HANG, cwd=ROOT)
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert "mode 0640" in proc.stderr and "chmod 600" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "robotd", "studio", CONFIG, "--control"],
                          capture_output=True, text=True, timeout=HANG, cwd=ROOT)
    assert proc.returncode == 2 and "--control: only with --attach" in proc.stderr


def test_a_fixed_token_from_the_file_or_the_environment_is_the_printed_one(tmp_path):
    f = tmp_path / "token"
    fixed = "Fixed_token-" * 3
    f.write_text(fixed + "\n")
    f.chmod(0o600)
    s = StudioProcess(*_light(("--token-file", str(f))))
    try:
        assert s.token == fixed
        cmdline = Path(f"/proc/{s.proc.pid}/cmdline").read_bytes().decode()
        assert fixed not in cmdline and "studio" in cmdline
    finally:
        assert s.stop() == 0
    env = dict(os.environ, **{ENV: fixed[::-1]})
    s = StudioProcess(*_light(), env=env)
    try:
        assert s.token == fixed[::-1]
    finally:
        assert s.stop() == 0


def test_other_hosts_warn_of_plain_http(capsys):
    lines = notes(StudioArgs(CONFIG, host="0.0.0.0"), 8080, "tok")
    err = capsys.readouterr().err
    assert "plain HTTP" in err and "ssh -N -L 8080:localhost:8080" in err and not lines
    lines = notes(StudioArgs(None, attach="/run/robotd/robotd.sock"), 8080, "tok")
    assert capsys.readouterr().err == ""
    assert lines[0].startswith("read-only") and "?token=tok" in lines[1]


# --- the page and the websocket ---------------------------------------------------------------
def test_http_without_the_token_gets_the_refusal_page_and_with_it_a_cookie(studio):
    for path in ("/", "/index.html", "/assets/index.js", "/?token=wrong" + studio.token[6:]):
        status, headers, body = _get(studio.address, path)
        page = body.decode()
        assert status == 403 and "needs its token" in page, (path, status)
        assert "<script" not in page and "viser" not in page.lower()
        assert headers["x-frame-options"] == "DENY"
    # the address with the token: the cookie, and on to the bare address
    status, headers, body = _get(studio.address, f"/?token={studio.token}")
    port = urlsplit(studio.address).port
    assert status == 303 and headers["location"] == "/" and body == b""
    cookie = headers["set-cookie"]
    assert cookie.startswith(f"robotd-studio-{port}={studio.token};")
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    status, headers, body = _get(studio.address, "/",
                                 {"Cookie": f"other=1; robotd-studio-{port}={studio.token}"})
    assert status == 200 and b"<script" in body and b"needs its token" not in body
    # another port's cookie is not this studio's
    status, _, _ = _get(studio.address, "/", {"Cookie": f"robotd-studio-{port + 1}="
                                                        f"{studio.token}"})
    assert status == 403
    # a Host that is not a loopback name (a page whose DNS name now points here)
    status, _, body = _get(studio.address, f"/?token={studio.token}",
                           {"Host": f"attacker.example:{port}"})
    assert status == 403 and b"loopback" in body


def test_a_websocket_without_the_token_is_refused_before_anything_is_sent(studio):
    from websockets.exceptions import InvalidStatus

    with pytest.raises(InvalidStatus) as err:
        ws_connect(studio.address, origin=studio.address)
    assert "needs its token" in _refused(err)
    with pytest.raises(InvalidStatus) as err:
        ws_connect(studio.address, token="x" * 43, origin=studio.address)
    assert "needs its token" in _refused(err)
    # on the wire: the handshake (with a viser message right behind it) gets the 403 and the
    # connection closes; no "101 Switching Protocols", not one websocket frame back
    u = urlsplit(studio.address)
    with socket.create_connection((u.hostname, u.port), timeout=HANG) as s:
        s.sendall(b"GET / HTTP/1.1\r\nHost: %s\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                  b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                  b"Sec-WebSocket-Protocol: viser-v1\r\n\r\n" % u.netloc.encode()
                  + b"\x82\x85abcd" + bytes(b ^ k for b, k in zip(b"hello", b"abcda", strict=True)))
        data = b""
        while chunk := s.recv(65536):
            data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 403") and b"101" not in head
    assert b"needs its token" in body and b"\x82" not in body


def test_a_page_of_another_origin_is_refused(studio):
    from websockets.exceptions import InvalidStatus

    port = urlsplit(studio.address).port
    for origin in ("http://attacker.example", f"http://127.0.0.1:{port + 1}", "null",
                   f"http://localhost:{port}"):  # (the browser asked for 127.0.0.1)
        with pytest.raises(InvalidStatus) as err:
            ws_connect(studio.address, token=studio.token, origin=origin)
        assert "another origin" in _refused(err), origin


def test_with_the_token_the_websocket_gets_the_scene_and_the_panel(studio):
    port = urlsplit(studio.address).port
    ways = [dict(token=studio.token, origin=studio.address),
            dict(headers={"Cookie": f"robotd-studio-{port}={studio.token}"},
                 origin=studio.address),
            dict(headers={"Authorization": f"token {studio.token}"})]  # a program: no Origin
    for kw in ways:
        with ws_connect(studio.address, **kw) as ws:
            ws.send(encode(camera_message()))

            def seen(msgs: list[dict]) -> bool:
                return any("robotd studio" in _markdown(m) for m in msgs) and \
                    any(m["type"] == "FrameMessage" and m["name"] == "/plan" for m in msgs)

            got = receive(ws, seen)
            assert any(m["type"] == "TransformControlsMessage" for m in got)  # gizmos (own
            # solver: a standalone studio drags its own plan)


# --- a real browser ---------------------------------------------------------------------------
def _page_text(driver) -> str:
    return driver.find_element("tag name", "body").text


def test_chromium_shows_the_figure_with_the_token_and_the_refusal_without(studio, chromium):
    pytest.importorskip("PIL")
    driver = chromium
    try:
        driver.get(studio.url)
        figure = wait_for_figure(driver)
        assert "needs its token" not in _page_text(driver)
        assert urlsplit(driver.current_url).query == ""  # the token left the address bar
        driver.refresh()  # a reload: the cookie carries the token
        again = wait_for_figure(driver)
        driver.delete_all_cookies()
        driver.get(studio.address)  # the bare address, no cookie
        t0 = time.monotonic()
        while "needs its token" not in _page_text(driver):
            assert time.monotonic() - t0 < HANG, _page_text(driver)
            time.sleep(0.2)
        refusal = screenshot(driver)
        assert "403" in _page_text(driver) and not driver.find_elements("tag name", "canvas")
    finally:
        leave(driver)
    # by content: the figure is a drawn scene, the refusal a white page with a few lines
    white = (refusal > 240).all(axis=2).mean()
    colours = len(np.unique(refusal.reshape(-1, 3), axis=0))
    assert white > 0.9 and colours < 300, (white, colours)
    for img in (figure, again):  # (the floor is near white too: colours, not whiteness)
        assert img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


# --- attached: read-only, and --control -------------------------------------------------------
@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    """One daemon for the attached studios (each test judges only the log lines of its own
    time); at the end it stops with status 0."""
    tmp = tmp_path_factory.mktemp("daemon")
    d = Rig(tmp, config=quick_config(tmp), notify=False, trace=False)
    try:
        d.wait_status(lambda s: s.get("state") == "running", "state running")
        yield d
        assert d.stop() == 0
    finally:
        d.kill()


def _buttons(msgs: list[dict]) -> dict[str, str]:
    return {m["props"]["label"]: m["uuid"] for m in msgs if m["type"] == "GuiButtonMessage"}


def _gizmo_position(msgs: list[dict], name: str) -> np.ndarray | None:
    pos = None
    for m in msgs:
        if m.get("name") == name and m["type"] == "SetPositionMessage":
            pos = np.array(m["position"], dtype=float)
    return pos


def _press(ws, uuid: str) -> None:
    from viser import _messages

    ws.send(encode(_messages.GuiUpdateMessage(uuid, {"value": True})))


def _drag(ws, name: str, position: np.ndarray) -> None:
    """What viser's browser client sends for a drag of the gizmo `name`."""
    from viser import _messages

    ws.send(encode(_messages.TransformControlsDragStartMessage(name)))
    ws.send(encode(_messages.TransformControlsUpdateMessage(
        name, (1.0, 0.0, 0.0, 0.0), tuple(float(x) for x in position))))
    ws.send(encode(_messages.TransformControlsDragEndMessage(name)))


def _panel(ws) -> list[dict]:
    ws.send(encode(camera_message()))
    return receive(ws, lambda ms: any("robotd studio" in _markdown(m) for m in ms)
                   and "free them (torque off)" not in _buttons(ms) and
                   "capture the present pose" in _buttons(ms))


def test_read_only_studio_sends_the_daemon_nothing_whatever_the_page_does(daemon, tmp_path,
                                                                         chromium):
    seen, logged = len(daemon.commands()), len(daemon.output())  # before this test
    s = StudioProcess("--attach", str(daemon.sock), "--port", str(free_port()), "--save",
                      str(tmp_path / "taught.yaml"))
    try:
        daemon.wait_log(r"state stream subscribed by robotd studio \(pid \d+", after=logged)
        assert "read-only" in s.output()
        before = daemon.status()["tracks"]
        with ws_connect(s.address, token=s.token, origin=s.address) as ws:
            msgs = _panel(ws)
            buttons = _buttons(msgs)
            assert not any(m["type"] == "TransformControlsMessage" for m in msgs)  # no gizmo
            assert not any("torque" in k for k in buttons), buttons
            # every button the page has, and drags of every gizmo a controlled studio has
            for uuid in buttons.values():
                _press(ws, uuid)
            for track in ("right_hand", "left_hand", "head_level", "com"):
                _drag(ws, f"/gizmo/{track}", np.array([0.1, -0.05, 0.3]))
            time.sleep(1.0)
        driver = chromium
        try:  # and in a real browser: click every button on the page
            driver.get(s.url)
            click(driver, "capture the present pose")  # the panel is there
            for b in patiently(lambda: driver.find_elements("tag name", "button")):
                try:
                    b.click()
                except Exception:  # noqa: BLE001 - a button hidden or moved: the next one
                    continue
            time.sleep(1.0)
        finally:
            leave(driver)
        assert daemon.commands()[seen:] == [], daemon.output()[logged:]
        ours = daemon.output()[logged:]
        assert "teaching" not in ours and "torque off" not in ours
        after = daemon.status()["tracks"]
        assert set(after) == set(before)
    finally:
        assert s.stop() == 0
    assert daemon.commands()[seen:] == []


def _stream_target(sock, track: str, want: np.ndarray | None = None,
                   timeout: float = HANG) -> np.ndarray:
    """The daemon's target of `track` (its state stream) once it is `want` (None: the first
    seen; else the last seen when it never gets there)."""
    from robotd.protocol.client import connect

    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.settimeout(timeout)
    connect(s, str(sock))
    s.sendall(b'{"cmd": "subscribe", "rate": 30}\n')
    f = s.makefile("rb")
    value = None
    t0 = time.monotonic()
    try:
        while time.monotonic() - t0 < timeout:
            frame = json.loads(f.readline())
            for tv in frame.get("tracks") or []:
                if tv["name"] == track:
                    value = np.array(tv["value"], dtype=float)
            if value is not None and (want is None or np.allclose(value, want, atol=1e-4)):
                break
    finally:
        s.close()
    assert value is not None
    return value


def test_with_control_a_drag_moves_the_target_and_teach_needs_the_confirmation(daemon, tmp_path,
                                                                                chromium):
    from viser import _messages

    s = StudioProcess("--attach", str(daemon.sock), "--control", "--port", str(free_port()),
                      "--save", str(tmp_path / "taught.yaml"))
    try:
        assert "in control" in s.output()
        with ws_connect(s.address, token=s.token, origin=s.address) as ws:
            ws.send(encode(camera_message()))
            msgs = receive(ws, lambda ms: _gizmo_position(ms, "/gizmo/right_hand") is not None
                           and "free them (torque off)" in _buttons(ms))
            here = _gizmo_position(msgs, "/gizmo/right_hand")
            status = daemon.status()
            before = _stream_target(daemon.sock, "right_hand")  # where the gizmo is drawn
            # a drag: the target goes where the gizmo was dragged to, named in the log
            goal = here + np.array([0.0, 0.0, 0.03])
            _drag(ws, "/gizmo/right_hand", goal)
            line = daemon.wait_log(r"command target track=\"right_hand\" value=\[[^\]]*\] "
                                   r"duration=[\d.]+ from robotd studio [^\n]*")
            peer = "{}:{}".format(*ws.local_address[:2])
            assert f"from robotd studio {s.address}, browser {peer} (pid {s.proc.pid}," in line
            assert np.isfinite(json.loads(line.split("value=")[1].split(" duration")[0])).all()
            want = before + np.array([0.0, 0.0, 0.03])  # a position track: moved as dragged
            got = _stream_target(daemon.sock, "right_hand", want)
            np.testing.assert_allclose(got, want, atol=1e-4)
            assert status["state"] == "running"
            # teach pressed by a page that never confirms: a dialog for it, no command
            buttons = _buttons(msgs)
            text = next(m["uuid"] for m in msgs if m["type"] == "GuiTextMessage"
                        and m["props"]["label"] == "joints to free")
            ws.send(encode(_messages.GuiUpdateMessage(text, {"value": "r_sho_pitch"})))
            _press(ws, buttons["free them (torque off)"])
            modal = receive(ws, lambda ms: any(m["type"] == "GuiModalMessage" for m in ms))
            assert any(m["type"] == "GuiModalMessage" and m["title"] == "Torque off?"
                       for m in modal)
            time.sleep(1.0)
            assert not [c for c in daemon.commands() if "command teach" in c]
            assert daemon.status()["state"] == "running"
        # in Chromium: the button asks, "yes, torque off" does it
        driver = chromium
        try:
            driver.get(s.url)
            click(driver, "free them (torque off)")
            time.sleep(1.0)
            assert not [c for c in daemon.commands() if "command teach" in c]
            assert daemon.status()["state"] == "running"
            click(driver, "yes, torque off")
            daemon.wait_log(r"command teach joints=\[\"r_sho_pitch\"\] from robotd studio "
                            rf"{s.address}, browser 127\.0\.0\.1:\d+")
            daemon.wait_status(lambda st: st["state"] == "teaching", "state teaching")
            click(driver, "end teaching (torque on, paused there)")
            click(driver, "cancel")
            time.sleep(1.0)
            assert daemon.status()["state"] == "teaching"
            click(driver, "end teaching (torque on, paused there)")
            click(driver, "yes, torque on")
            daemon.wait_status(lambda st: st["state"] == "paused", "state paused")
        finally:
            leave(driver)
    finally:
        assert s.stop() == 0
