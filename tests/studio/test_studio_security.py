"""The studio as a hostile page or a careless user would try it.

- file fields take names in the data folder: paths, ``..``, links out and
  special files are refused, and nothing outside the folder is read or written;
- the websocket handshake refuses a foreign Origin, a Host that is not the bound
  one (DNS rebinding) and, when a token is set, a connection without it;
- a refused load leaves the parameters as they were and says why;
- two tabs storming one slider agree with what the server plans with.
"""

from __future__ import annotations

import asyncio
import os
import socket
import threading
import time
from pathlib import Path

import msgspec
import pytest
import viser
from run_files import synthetic_record
from studio_testing import free_port, relaxed_defaults
from websockets.datastructures import Headers
from websockets.http11 import Request

from studio.datafiles import DataFileError, DataFolder, check_name
from studio.guard import HandshakeGuard, bind_problem, is_loopback
from studio.panels._base import Panel
from studio.runner import run_bytes

# --------------------------------------------------------------------------- the data folder


@pytest.mark.parametrize(
    "name",
    ["../evil", "/etc/passwd", "sub/x", "..", ".hidden", "", "   ", "a\0b", "x" * 80, "a\\b",
     "~/.bashrc", "evil.npz", "tab\tname"],
)  # fmt: skip
def test_names_that_are_not_plain_file_names_are_refused(name):
    with pytest.raises(DataFileError):
        check_name(name, ".toml")


def test_a_name_gets_its_suffix():
    assert check_name("light board", ".toml") == "light board.toml"
    assert check_name("run-2.npz", ".npz") == "run-2.npz"


def _outside_listing(tmp_path):
    return sorted(p.name for p in tmp_path.iterdir())


def test_links_out_are_refused_and_nothing_outside_changes(tmp_path):
    folder = DataFolder(tmp_path / "data")
    secret = tmp_path / "secret.toml"
    secret.write_text("a = 1\n")
    os.symlink(secret, folder.root / "link.toml")
    os.symlink(tmp_path / "new.toml", folder.root / "dangling.toml")
    before = _outside_listing(tmp_path)
    for name in ("link", "dangling"):
        with pytest.raises(DataFileError, match="links out"):
            folder.read_bytes(name, ".toml", 1000)
        with pytest.raises(DataFileError, match="links out"):
            folder.write_bytes(name, ".toml", b"b = 2\n")
    assert secret.read_text() == "a = 1\n"
    assert _outside_listing(tmp_path) == before
    assert folder.names(".toml") == []


def test_special_files_are_refused_without_blocking(tmp_path):
    folder = DataFolder(tmp_path)
    os.mkfifo(tmp_path / "fifo.toml")  # a blocking open would hang this test
    os.symlink("/dev/zero", tmp_path / "zero.toml")  # a link out, and a device
    (tmp_path / "dir.toml").mkdir()
    sock = socket.socket(socket.AF_UNIX)
    sock.bind(str(tmp_path / "sock.toml"))
    try:
        for name, why in (("fifo", "FIFO"), ("zero", "links out"), ("dir", "folder"),
                          ("sock", "socket")):  # fmt: skip
            with pytest.raises(DataFileError, match=why):
                folder.read_bytes(name, ".toml", 1 << 20)
            with pytest.raises(DataFileError):
                folder.write_bytes(name, ".toml", b"x")
        assert folder.names(".toml") == []
    finally:
        sock.close()


def test_reads_are_bounded(tmp_path):
    folder = DataFolder(tmp_path)
    folder.write_bytes("big", ".toml", b"#" * 2000)
    assert len(folder.read_bytes("big", ".toml", 2000)) == 2000
    with pytest.raises(DataFileError, match="more than the 1999 allowed"):
        folder.read_bytes("big", ".toml", 1999)


def test_writes_replace_atomically_and_list_newest_first(tmp_path):
    folder = DataFolder(tmp_path / "new" / "data")  # created on first use
    folder.write_bytes("a", ".toml", b"1")
    os.utime(folder.root / "a.toml", (1.0, 1.0))
    folder.write_bytes("b", ".toml", b"2")
    folder.write_bytes("a", ".toml", b"3")
    assert (folder.root / "a.toml").read_bytes() == b"3"
    assert folder.names(".toml")[0] == "a.toml" and set(folder.names(".toml")) == {
        "a.toml",
        "b.toml",
    }
    assert not [p for p in folder.root.iterdir() if p.name.startswith(".part")]


# --------------------------------------------------------------------------- the handshake guard


def _request(host: str, origin: str | None = None, path: str = "/", cookie: str = "") -> Request:
    headers = Headers({"Host": host})
    if origin is not None:
        headers["Origin"] = origin
    if cookie:
        headers["Cookie"] = cookie
    return Request(path, headers)


def test_the_guard_refuses_foreign_origins_and_hosts():
    guard = HandshakeGuard("127.0.0.1", port=8080)
    assert guard.reason(_request("127.0.0.1:8080")) == ""
    assert guard.reason(_request("localhost:8080", "http://localhost:8080")) == ""
    assert guard.reason(_request("127.0.0.1:8080", "http://127.0.0.1:8080")) == ""
    for host, origin in (
        ("127.0.0.1:8080", "http://evil.example"),
        ("127.0.0.1:8080", "http://127.0.0.1:8081"),
        ("127.0.0.1:8080", "null"),
        ("127.0.0.1:8080", "http://localhost:8080"),  # not the page's own origin
        ("evil.example:8080", "http://evil.example:8080"),  # DNS rebinding
        ("127.0.0.1:9999", None),
        ("", None),
    ):
        assert guard.reason(_request(host, origin)), (host, origin)


def test_the_guard_requires_the_token_when_set():
    guard = HandshakeGuard("0.0.0.0", port=8080, token="s3cret")
    assert "token" in guard.reason(_request("192.168.1.7:8080"))
    assert "token" in guard.reason(_request("192.168.1.7:8080", path="/?token=wrong"))
    assert guard.reason(_request("192.168.1.7:8080", path="/?token=s3cret")) == ""
    cookie = f"{guard.cookie_name}=s3cret"
    assert guard.reason(_request("192.168.1.7:8080", cookie=cookie)) == ""
    assert "Host" in guard.reason(_request("evil.example:8080", path="/?token=s3cret"))
    assert not is_loopback("0.0.0.0") and is_loopback("127.0.0.1") and is_loopback("::1")


def _handshake(port: int, origin: str | None = None, host: str | None = None, path: str = "/"):
    """The status line and body of a raw websocket upgrade request, as a page would send."""
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {host or f'127.0.0.1:{port}'}",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        f"Sec-WebSocket-Protocol: viser-v{viser.__version__}",
    ]
    if origin is not None:
        lines.append(f"Origin: {origin}")
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = s.recv(4096)
            if not chunk:
                break
            head += chunk
    return head.split(b"\r\n", 1)[0].decode(), head


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    from studio.app import StudioApp

    app = StudioApp(
        port=free_port(),
        debounce_s=0.005,
        settings=relaxed_defaults(),
        data_dir=tmp_path_factory.mktemp("data"),
    )
    assert app.wait_idle(180)
    yield app
    app.stop()


def test_a_foreign_page_gets_nothing(studio):
    port = studio.port
    assert _handshake(port)[0].endswith("101 Switching Protocols")
    assert _handshake(port, f"http://127.0.0.1:{port}")[0].endswith("101 Switching Protocols")
    status, raw = _handshake(port, "http://evil.example")
    assert status.endswith("403 Forbidden") and b"Origin" in raw
    status, raw = _handshake(port, f"http://evil.example:{port}", host=f"evil.example:{port}")
    assert status.endswith("403 Forbidden") and b"Host" in raw
    assert studio.url == f"http://127.0.0.1:{port}"


def test_a_page_from_another_port_gets_nothing_in_chromium(studio, chromium):
    """A real page served from another origin (here: another port of 127.0.0.1) opens a
    websocket to the studio and fetches its page: the browser sends its Origin, the
    handshake is refused, and the page learns nothing (the studio's own page works)."""
    import http.server

    from playwright.sync_api import sync_playwright
    from studio_testing import CHROMIUM_ARGS

    target = f"127.0.0.1:{studio.port}"
    page_html = f"""<!doctype html><script>
      window.result = new Promise((done) => {{
        const ws = new WebSocket("ws://{target}", "viser-v{viser.__version__}");
        ws.binaryType = "arraybuffer";
        let got = 0;
        ws.onmessage = () => {{ got += 1; }};
        ws.onopen = () => setTimeout(() => done("open, " + got + " messages"), 500);
        ws.onclose = (e) => done("closed " + e.code + ", " + got + " messages");
      }});
      window.fetched = fetch("http://{target}/").then((r) => r.text()).then(
        (t) => "read " + t.length + " characters", (e) => "fetch failed");
    </script>""".encode()

    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self):  # the http.server API
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page_html)

        def log_message(self, *_args):
            pass

    foreign = http.server.ThreadingHTTPServer(("127.0.0.1", free_port()), Page)
    threading.Thread(target=foreign.serve_forever, daemon=True).start()
    before = len(studio.guard.refused)
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=chromium, headless=True,
                                         args=CHROMIUM_ARGS)  # fmt: skip
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{foreign.server_address[1]}/", timeout=120_000)
            result = page.evaluate("window.result")
            fetched = page.evaluate("window.fetched")
            own = browser.new_page()  # the studio's own page still connects
            own.goto(studio.url, timeout=120_000)
            own.wait_for_selector("#cheetah-status", timeout=120_000)
            browser.close()
    finally:
        foreign.shutdown()
    assert result == "closed 1006, 0 messages", result
    assert fetched == "fetch failed", fetched
    reasons = [why for _, why in list(studio.guard.refused)[before:]]
    assert len(reasons) >= 2 and all("Origin" in why for why in reasons), reasons


def test_a_button_group_click_passes_the_input_filter():
    """A page sends the label of the clicked button of a group (viser's ButtonGroup.tsx):
    the filter must pass it (it dropped it as "not a bool": the preset buttons were dead)."""
    from studio.guard import acceptable_input

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        group = server.gui.add_button_group("g", options=("Save", "Load"))
        button = server.gui.add_button("b")
        assert acceptable_input(group, {"value": "Save"}) == ""
        assert acceptable_input(group, {"value": "Load"}) == ""
        for junk in (True, "Delete", 3, None):
            assert acceptable_input(group, {"value": junk}) != ""
        assert acceptable_input(button, {"value": True}) == ""
        assert acceptable_input(button, {"value": "Save"}) != ""
    finally:
        server.stop()


def test_an_integer_input_refuses_a_value_past_64_bits():
    """viser casts an int input's value with int() and forwards it to the other tabs;
    int(-1e300) cannot be encoded, and the failed send closed every other tab (CI stop 25)."""
    from studio.guard import acceptable_input

    server = viser.ViserServer(port=free_port(), verbose=False)
    try:
        count = server.gui.add_number("n", initial_value=3, step=1)
        real = server.gui.add_number("x", initial_value=0.5)
        for ok in (7, 7.0, -(2**63), 2**63 - 1):
            assert acceptable_input(count, {"value": ok}) == "", ok
        for junk in (-1e300, 1e19, 2**63, -(2**63) - 1):
            assert "64-bit" in acceptable_input(count, {"value": junk}), junk
        assert acceptable_input(real, {"value": -1e300}) == ""  # a float input holds it
    finally:
        server.stop()


def test_the_preset_buttons_work_from_chromium(studio, chromium):
    """Clicking Save in the Presets tab of a real page saves (end to end through the filter)."""
    from playwright.sync_api import sync_playwright
    from studio_testing import CHROMIUM_ARGS

    studio.presets._name.value = "clicked"
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, headless=True, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.set_default_timeout(120_000)
        page.goto(studio.url)
        page.wait_for_selector("#cheetah-status")
        page.get_by_role("tab", name="Presets").click()
        page.get_by_role("button", name="Save", exact=True).click()
        page.wait_for_function(
            "() => document.body.innerText.includes('saved clicked.toml')", timeout=60_000
        )
        browser.close()
    assert (studio.data.root / "clicked.toml").is_file()
    assert "saved `clicked.toml`" in studio.presets.message


def test_a_token_guards_every_connection(tmp_path):
    from studio.app import StudioApp

    app = StudioApp(port=free_port(), data_dir=tmp_path, token="tok-123")
    try:
        assert app.url.endswith("/?token=tok-123")
        assert _handshake(app.port)[0].endswith("403 Forbidden")
        assert _handshake(app.port, path="/?token=tok-123")[0].endswith("101 Switching Protocols")
    finally:
        app.stop()


@pytest.mark.parametrize(
    ("flags", "why"),
    [({"host": "evil.example"}, "--host: cannot resolve 'evil.example'"),
     ({"host": "192.0.2.77"}, "--host: cannot listen on '192.0.2.77'"),  # TEST-NET-1: not ours
     ({"data_dir": "/dev/null"}, "--data-dir: /dev/null exists and is not a folder"),
     ({"data_dir": "/etc/hostname/data"}, "is not a folder, so /etc/hostname/data cannot")],
)  # fmt: skip
def test_the_studio_command_refuses_a_host_or_data_folder_it_cannot_use(
    capsys, monkeypatch, flags, why
):
    """Before: a foreign host hung the studio (viser retried port after port), and a data
    folder in /dev/null was accepted until the first save."""
    import studio.app
    from studio import cli

    def reached(**_kw):
        raise AssertionError("the studio was started")

    monkeypatch.setattr(studio.app, "serve", reached)
    with pytest.raises(SystemExit) as info:
        cli.COMMANDS["studio"](**{"port": free_port(), **flags})
    assert info.value.code == 2 and why in capsys.readouterr().err


def test_a_host_and_a_data_folder_the_studio_can_use_pass(tmp_path):
    assert bind_problem("127.0.0.1", free_port()) == ""
    assert bind_problem("localhost", free_port()) == ""
    assert DataFolder(tmp_path / "new" / "data").problem() == ""
    assert not (tmp_path / "new").exists()  # asking does not create it


# --------------------------------------------------------------------------- the file fields


def test_preset_fields_never_leave_the_data_folder(studio, tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    before = studio.settings
    for name in (str(outside / "p.toml"), "../p", "../../outside/p", "~/p"):
        assert studio.presets.save(name) is None
        assert "not saved" in studio.presets.message
        assert studio.presets.load(name) is None
        assert "not loaded" in studio.presets.message
    assert list(outside.iterdir()) == [] and studio.settings == before
    assert studio.presets.save("mine") is not None
    assert "mine.toml" in studio.presets.listed
    assert studio.presets.load("mine") == before


def test_a_refused_preset_load_keeps_the_parameters(studio):
    before = studio.settings
    root = studio.data.root
    (root / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000)
    (root / "bool.toml").write_text("[robot]\nspeed_mps = true\n")
    os.mkfifo(root / "fifo.toml")
    for name, why in (("deep", "nested too deep"), ("bool", "speed_mps"), ("fifo", "FIFO")):
        assert studio.presets.load(name) is None
        assert why in studio.presets.message
        assert studio.settings == before


def test_run_fields_never_leave_the_data_folder(studio, tmp_path):
    panel, runner = studio.live.panel, studio.live.runner
    runner.record = synthetic_record()
    shown = runner.record
    assert panel.save("../run") is None and "not saved" in panel.file_message
    assert panel.save(str(tmp_path / "run.npz")) is None
    assert not (tmp_path / "run.npz").exists()
    assert panel.save("good") is not None and "good.npz" in panel.listed
    (studio.data.root / "broken.npz").write_bytes(run_bytes(shown)[:500])
    assert panel.load("broken") is None and "not loaded" in panel.file_message
    assert runner.record is shown
    assert panel.load("good") is not None and len(runner.record.frames) == len(shown.frames)


def _drain_callbacks(studio) -> None:
    """Return once every GUI callback queued so far has finished.

    viser runs callbacks on a thread pool, first queued first started: when one
    sentinel per worker holds every worker at a barrier, each worker has finished
    whatever it ran before.
    """
    pool = studio.server.gui._thread_executor
    workers = pool._max_workers
    barrier = threading.Barrier(workers + 1)
    held = [pool.submit(barrier.wait, 120) for _ in range(workers)]
    barrier.wait(120)
    for f in held:
        f.result(120)


def _tree(root) -> dict[str, tuple[int, int]]:
    """(size, mtime) of every file under ``root``, by relative path."""
    out = {}
    for path in root.rglob("*"):
        if path.is_file() and not path.is_symlink():
            st = path.stat()
            out[str(path.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


def test_no_text_in_any_field_reaches_outside_the_data_folder(studio, tmp_path, monkeypatch):
    """From a tab, as a user or a hostile page would: every text field of the GUI gets a
    path out (relative, absolute, ``~``), then every button and button-group option is
    pressed. Nothing outside the data folder appears or changes (the working folder, the
    data folder's parent and the absolute target are watched)."""
    from viser._gui_handles import GuiButtonGroupHandle
    from viser._messages import GuiUpdateMessage

    monkeypatch.chdir(tmp_path)
    target = tmp_path / "abs"
    target.mkdir()
    (target / "victim.toml").write_text("a = 1\n")
    watched = [tmp_path, studio.data.root.parent]
    before = [_tree(root) for root in watched]
    inputs = list(studio.server.gui._gui_input_handle_from_uuid.values())
    texts = [h for h in inputs if isinstance(h._impl.value, str) and not h._impl.is_button
             and getattr(h._impl.props, "options", None) is None]  # fmt: skip
    assert len(texts) >= 2  # the preset and run name fields at least
    handled = threading.Semaphore(0)
    websock = studio.server._websock_server
    websock._incoming_handlers[GuiUpdateMessage].insert(0, lambda _c, _m: handled.release())
    connected = threading.Semaphore(0)
    studio.server.on_client_connect(lambda _client: connected.release())
    studio.live.runner.record = synthetic_record()  # a finished run: "save" has work to do
    tab = _Tab(studio.port, "none")
    sent = 0

    def send(handle, value) -> None:
        nonlocal sent
        message = {"type": "GuiUpdateMessage", "uuid": handle._impl.uuid,
                   "updates": {"value": value}}  # fmt: skip
        tab.ws.send(msgspec.msgpack.encode(message))
        sent += 1

    try:
        assert connected.acquire(timeout=60)
        for path in ("../escape", "../../escape", str(target / "victim"), str(target / "new"),
                     "~/escape", f"{studio.data.root}/../escape"):  # fmt: skip
            for h in texts:
                send(h, path)
            for h in inputs:
                if isinstance(h, GuiButtonGroupHandle):  # a click sends the button's label
                    for option in h._impl.props.options:
                        send(h, option)
                elif h._impl.is_button:
                    send(h, True)
        for _ in range(sent):
            assert handled.acquire(timeout=60)
        loop = websock._background_event_loop
        asyncio.run_coroutine_threadsafe(asyncio.sleep(0), loop).result(60)  # all dispatched
        _drain_callbacks(studio)
        studio.live.runner.stop()
        assert studio.wait_idle(120)
    finally:
        websock._incoming_handlers[GuiUpdateMessage].pop(0)
        tab.close()
    assert not (Path.home() / "escape.toml").exists() and not (Path.home() / "escape.npz").exists()
    assert [_tree(root) for root in watched] == before
    assert (target / "victim.toml").read_text() == "a = 1\n"


# --------------------------------------------------------------------------- concurrent tabs


class _Slider:
    """A widget whose reads can be held, to force two callbacks to interleave."""

    def __init__(self, value: float):
        self.value = value
        self.read_started = threading.Event()
        self.release = threading.Event()
        self.hold = False


class _OnePanel(Panel[float]):
    def __init__(self, widget: _Slider, on_change):
        super().__init__(widget.value, on_change)
        self.widget = widget

    def _read(self) -> float:
        value = self.widget.value
        if self.widget.hold:
            self.widget.hold = False
            self.widget.read_started.set()
            self.widget.release.wait(30)
        return value

    def _write(self, params: float) -> None:
        self.widget.value = params


def test_a_stale_callback_cannot_overwrite_a_newer_edit():
    """Tab A's callback reads 0.36 and stalls; tab B sets 0.33; A must not win."""
    widget = _Slider(0.30)
    submitted: list[float] = []
    panel = _OnePanel(widget, lambda: submitted.append(panel.params))
    widget.value, widget.hold = 0.36, True
    a = threading.Thread(target=panel._changed)
    a.start()
    assert widget.read_started.wait(30)
    widget.value = 0.33  # tab B's edit lands while A holds its stale read
    b = threading.Thread(target=panel._changed)
    b.start()
    widget.release.set()
    a.join(30)
    b.join(30)
    assert panel.params == widget.value == 0.33
    assert submitted[-1] == 0.33


class _Tab:
    """A websocket client that edits one GUI input and tracks the value it is shown."""

    def __init__(self, port: int, uuid: str):
        import websockets.sync.client as ws_client

        self.uuid = uuid
        self.seen: float | None = None
        self.error = ""
        self.got = threading.Condition()
        self.ws = ws_client.connect(
            f"ws://127.0.0.1:{port}",
            subprotocols=[f"viser-v{viser.__version__}"],
            max_size=None,
            compression=None,
        )
        # viser runs a tab's callbacks once the tab has reported its camera, as a browser does.
        camera = {
            "type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0),
            "position": (3.6, -6.5, 2.0), "fov": 0.78, "near": 0.01, "far": 1000.0,
            "image_height": 900, "image_width": 1400, "look_at": (3.6, 0.0, 0.3),
            "up_direction": (0.0, 0.0, 1.0),
        }  # fmt: skip
        self.ws.send(msgspec.msgpack.encode(camera))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        import zstandard

        dctx = zstandard.ZstdDecompressor()
        try:
            for raw in self.ws:
                if not isinstance(raw, bytes):
                    continue
                size = int.from_bytes(raw[0:8], "little")
                csize = int.from_bytes(raw[8:16], "little")
                payload = msgspec.msgpack.decode(
                    dctx.decompress(raw[16 : 16 + csize], max_output_size=size)
                )
                for msg in payload.get("messages", ()):
                    if msg.get("type") == "GuiUpdateMessage" and msg.get("uuid") == self.uuid:
                        value = msg.get("updates", {}).get("value")
                        if value is not None:
                            with self.got:
                                self.seen = float(value)
                                self.got.notify_all()
        except Exception as err:  # the connection closed at the end of the test
            self.error = f"{type(err).__name__}: {err}"

    def set(self, value: float) -> None:
        self.seen = value  # a tab shows what it typed (viser does not echo it back)
        message = {"type": "GuiUpdateMessage", "uuid": self.uuid, "updates": {"value": value}}
        self.ws.send(msgspec.msgpack.encode(message))

    def wait_seen(self, value: float, timeout_s: float = 60.0) -> bool:
        with self.got:
            return self.got.wait_for(lambda: self.seen == value, timeout_s)

    def close(self) -> None:
        self.ws.close()


def test_two_tabs_storming_agree_with_the_server(studio):
    """Two tabs storm v0 at once; when the server has handled every edit, the slider,
    the panel's parameters and the plan agree (what the issue saw: 0.33 vs 0.36)."""
    from viser._messages import GuiUpdateMessage

    slider = studio.robot._speed
    uuid = slider._impl.uuid
    values = [round(1.5 + 0.05 * k, 2) for k in range(40)]
    handled = threading.Semaphore(0)

    def count(_client_id, message) -> None:  # runs after viser's own handler of it
        if message.uuid == uuid:
            handled.release()

    settled = threading.Condition()
    on_change = studio.robot._on_change

    def watch() -> None:
        on_change()
        with settled:
            settled.notify_all()

    read = studio.robot._read

    def slow_read():
        # Widen the window between reading the widgets and storing the parameters, so
        # callbacks of the two tabs overlap (the outcome with the lock does not depend on it).
        value = read()
        time.sleep(0.003)
        return value

    studio.robot._on_change = watch
    studio.robot._read = slow_read
    studio.server._websock_server.register_handler(GuiUpdateMessage, count)
    connected = threading.Semaphore(0)
    studio.server.on_client_connect(lambda _client: connected.release())
    tabs = [_Tab(studio.port, uuid), _Tab(studio.port, uuid)]
    try:
        assert connected.acquire(timeout=60) and connected.acquire(timeout=60)
        for k, v in enumerate(values):
            tabs[k % 2].set(v)
            tabs[(k + 1) % 2].set(values[-1 - k])
        for _ in range(2 * len(values)):
            assert handled.acquire(timeout=60), "an edit was never handled"
        final = slider.value  # every edit is applied to the widget: this one was last
        with settled:
            assert settled.wait_for(lambda: studio.robot.params.speed_mps == final, 60)
        assert studio.wait_idle(120)
        assert slider.value == final == studio.robot.params.speed_mps
        assert studio.last.plan.settings.robot.speed_mps == final
        assert studio.settings.robot.speed_mps == final  # what a run or a preset would use
    finally:
        studio.server._websock_server.unregister_handler(GuiUpdateMessage, count)
        studio.robot._on_change = on_change
        studio.robot._read = read
        for t in tabs:
            t.close()


def test_the_printed_url_with_its_token_opens_the_studio_in_a_browser(chromium, tmp_path):
    """The token of the URL becomes a cookie, which the page's websocket then carries."""
    from playwright.sync_api import sync_playwright
    from studio_testing import CHROMIUM_ARGS

    from studio.app import StudioApp

    app = StudioApp(port=free_port(), data_dir=tmp_path, token="tok-456")
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=chromium, headless=True, args=CHROMIUM_ARGS
            )
            page = browser.new_page()
            bare = page.goto(app.url.split("/?")[0], timeout=120_000)
            assert bare.status == 403 and "token" in page.content()
            page.goto(app.url, timeout=120_000)
            page.wait_for_selector("#cheetah-status", timeout=120_000)  # the GUI came over the ws
            browser.close()
        assert all("token" in why for _, why in app.guard.refused)
    finally:
        app.stop()


def test_random_gui_messages_from_two_tabs_never_raise_in_the_studio(studio, monkeypatch):
    """Junk values for every input of the panels, from two tabs at once: no callback of
    ours raises, and the studio plans again once the panels are set."""
    import asyncio
    import random

    import viser._gui_api as gui_api
    from viser._messages import GuiUpdateMessage

    failures: list[BaseException] = []
    original = gui_api.print_threadpool_errors

    def collect(future) -> None:
        if not future.cancelled() and future.exception() is not None:
            failures.append(future.exception())
        original(future)

    monkeypatch.setattr(gui_api, "print_threadpool_errors", collect)
    inputs = [
        h
        for h in studio.server.gui._gui_input_handle_from_uuid.values()
        if not h._impl.is_button and isinstance(h._impl.value, float | int | str | bool | tuple)
    ]
    rng = random.Random(18)
    junk = [
        float("nan"), float("inf"), -1e300, 0.0, -5.0, 1e9, 7, True, False, "", "x" * 300,
        "../../etc/passwd", "3.5, nan", "auto", [1.0, float("nan")], [0.0, 0.0, 0.0],
    ]  # fmt: skip
    received = threading.Semaphore(0)
    websock = studio.server._websock_server
    # First in line, so it counts a message even when viser's own handler rejects it.
    websock._incoming_handlers[GuiUpdateMessage].insert(0, lambda _c, _m: received.release())
    connected = threading.Semaphore(0)
    studio.server.on_client_connect(lambda _client: connected.release())
    tabs = [_Tab(studio.port, "none"), _Tab(studio.port, "none")]
    sent = 300
    try:
        assert connected.acquire(timeout=60) and connected.acquire(timeout=60)
        for k in range(sent):
            handle = rng.choice(inputs)
            message = {
                "type": "GuiUpdateMessage",
                "uuid": handle._impl.uuid,
                "updates": {"value": rng.choice(junk)},
            }
            tabs[k % 2].ws.send(msgspec.msgpack.encode(message))
        for _ in range(sent):
            assert received.acquire(timeout=60)
        # Each message is handled in one step of viser's event loop: this runs after them.
        loop = websock._background_event_loop
        asyncio.run_coroutine_threadsafe(asyncio.sleep(0), loop).result(60)
    finally:
        websock._incoming_handlers[GuiUpdateMessage].pop(0)
        for t in tabs:
            t.close()
    settings = relaxed_defaults()
    studio.apply_settings(settings)  # callbacks still queued now read these values
    assert studio.wait_idle(120)
    assert studio.settings == settings
    assert "PLANNER ERROR" not in studio.status_text
    ours = [e for e in failures if any("/studio/" in f for f in _frames(e))]
    assert not ours, ours[:3]
    assert studio.inputs.dropped  # the junk was stopped before viser applied it


def _frames(err: BaseException) -> list[str]:
    import traceback

    return [f.filename for f in traceback.extract_tb(err.__traceback__)]
