"""Several tabs editing one input at once end up showing what the server plans with.

viser forwards a tab's edit to the other tabs, never back to the tab that made it.
When two tabs' edits cross on the wire, the tab whose edit the server handled last
then receives the other tab's earlier value and shows it, while the server plans
with its own: the issue saw a slider at 0.33 and plans, runs and presets at 0.36.
The studio re-sends an input's value to every tab once its edits settle
(``studio.guard.InputFilter``); these tests drive two real websocket clients.
"""

from __future__ import annotations

import threading
import time

import msgspec
import pytest
import viser
from studio_testing import free_port, relaxed_defaults


class Tab:
    """A websocket client like a browser tab: sends GUI edits, tracks what one input shows.

    Args:
        port: The studio's port.
        uuid: The GUI input whose shown value is tracked ("none" for none).
    """

    def __init__(self, port: int, uuid: str):
        import websockets.sync.client as ws_client

        self.uuid = uuid
        self.seen: object = None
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
                        updates = msg.get("updates", {})
                        if "value" in updates:
                            with self.got:
                                self.seen = updates["value"]
                                self.got.notify_all()
        except Exception as err:  # the connection closed at the end of the test
            self.error = f"{type(err).__name__}: {err}"

    def set(self, value: object) -> None:
        """Edit the tracked input, as a user's drag or typing does."""
        self.type(value)
        self.send_typed()

    def type(self, value: object) -> None:
        """Show ``value`` as typed; its message leaves with :meth:`send_typed` (a slow link)."""
        with self.got:
            self.seen = value  # a tab shows what it typed (viser does not echo it back)
            self._typed = value

    def send_typed(self) -> None:
        """Send the last typed value to the server."""
        message = {"type": "GuiUpdateMessage", "uuid": self.uuid, "updates": {"value": self._typed}}
        self.ws.send(msgspec.msgpack.encode(message))

    def wait_seen(self, value: object, timeout_s: float = 60.0) -> bool:
        """Whether the tab shows ``value`` within ``timeout_s`` (a hang guard, not a timing)."""
        with self.got:
            return self.got.wait_for(lambda: self.seen == value, timeout_s)

    def close(self) -> None:
        self.ws.close()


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


def _storm(studio, handle, values_a, values_b, crossing):
    """Two tabs send ``values_a`` and ``values_b`` interleaved, each pair back to back,
    then one pair of edits crosses on a slow link: tab 1 types ``crossing[1]``, tab 0's
    ``crossing[0]`` reaches the server and tab 1 first, then tab 1's edit arrives. Returns
    the tabs once the server has handled every edit (``crossing[1]`` last)."""
    from viser._messages import GuiUpdateMessage

    uuid = handle._impl.uuid
    handled = threading.Semaphore(0)

    def count(_client_id, message) -> None:  # runs after viser's own handler of it
        if message.uuid == uuid:
            handled.release()

    websock = studio.server._websock_server
    websock.register_handler(GuiUpdateMessage, count)
    connected = threading.Semaphore(0)
    studio.server.on_client_connect(lambda _client: connected.release())
    tabs = [Tab(studio.port, uuid), Tab(studio.port, uuid)]
    try:
        assert connected.acquire(timeout=60) and connected.acquire(timeout=60)
        for a, b in zip(values_a, values_b, strict=True):
            tabs[0].set(a)
            tabs[1].set(b)
        for _ in range(len(values_a) + len(values_b)):
            assert handled.acquire(timeout=60), "an edit was never handled"
        # On localhost, edits sent back to back reach the server within one flush of
        # viser's outgoing buffer, which keeps the last forward only: the crossing that a
        # real network makes (and that the issue saw) is made here by hand.
        tabs[1].type(crossing[1])
        tabs[0].set(crossing[0])
        assert tabs[1].wait_seen(crossing[0]), "tab 0's edit never reached tab 1"
        tabs[1].send_typed()
        for _ in range(2):
            assert handled.acquire(timeout=60), "an edit was never handled"
    except BaseException:
        for t in tabs:
            t.close()
        raise
    finally:
        websock.unregister_handler(GuiUpdateMessage, count)
    return tabs


def test_two_tabs_storming_the_speed_slider_show_what_the_server_plans_with(studio):
    """Afterwards the slider, the panel, the plan, the settings a run or preset would use
    and what each tab shows are one value (the issue: 0.33 shown, 0.36 used)."""
    slider = studio.robot._speed
    values = [round(1.5 + 0.05 * k, 2) for k in range(40)]
    settled = threading.Condition()
    on_change, read = studio.robot._on_change, studio.robot._read

    def watch() -> None:
        on_change()
        with settled:
            settled.notify_all()

    def slow_read():
        # Widen the window between reading the widgets and storing the parameters, so
        # callbacks of the two tabs overlap (the outcome with the lock does not depend on it).
        value = read()
        time.sleep(0.003)
        return value

    studio.robot._on_change, studio.robot._read = watch, slow_read
    try:
        tabs = _storm(studio, slider, values, values[::-1], (3.6, 3.65))
        try:
            final = slider.value  # every edit is applied to the widget: this one was last
            assert final == 3.65
            with settled:
                assert settled.wait_for(lambda: studio.robot.params.speed_mps == final, 60)
            assert studio.wait_idle(120)
            shown = [t.wait_seen(final, 30) for t in tabs]
            assert shown == [True, True], (
                f"server {final}, tabs show {[t.seen for t in tabs]} ({tabs[0].error})"
            )
            assert slider.value == final == studio.robot.params.speed_mps
            assert studio.last.plan.settings.robot.speed_mps == final
            assert studio.settings.robot.speed_mps == final  # what a run or a preset would use
            assert [t.seen for t in tabs] == [final, final]
        finally:
            for t in tabs:
                t.close()
    finally:
        studio.robot._on_change, studio.robot._read = on_change, read


def test_two_tabs_storming_a_form_field_show_what_the_panel_holds(studio):
    """The same for a number of a generated form (the jump panel's), whose panel
    rebuilds a whole ``JumpParams`` from every widget at each edit."""
    form = studio.jump._form
    name = "max_solve_time_s"  # any value above the relaxed 30 s is valid and cheap
    assert form._kinds[name] == "float"
    handle = form._widgets[name]
    start = float(handle.value)
    values = [round(start * (1.0 + 0.01 * k), 6) for k in range(1, 31)]
    crossing = (round(start * 1.5, 6), round(start * 1.6, 6))
    tabs = _storm(studio, handle, values, values[::-1], crossing)
    try:
        final = handle.value
        assert final == crossing[1]
        assert studio.wait_idle(120)
        shown = [t.wait_seen(final, 30) for t in tabs]
        assert shown == [True, True], f"server {final}, tabs show {[t.seen for t in tabs]}"
        assert getattr(studio.jump.params, name) == final
        assert getattr(studio.settings.jump, name) == final
    finally:
        for t in tabs:
            t.close()
