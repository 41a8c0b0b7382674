"""A headless viewer: connects to the studio like a browser tab and counts what it receives.

Used by the live tests and ``bench/bench_studio_live.py`` to measure the
frame rate a client actually gets (not just what the server queued). It
speaks viser's wire protocol (websocket subprotocol ``viser-v<version>``;
each binary message is two little-endian uint64 sizes, a zstd-compressed
msgpack dict with ``messages``, then raw buffers) and records, per message
window, the wall time and the poses sent for one scene node.
"""

from __future__ import annotations

import asyncio
import threading
import time

import msgspec
import viser
import websockets
import zstandard

TRACKED_NODE = "/live/robot/torso"

# The camera report a browser tab sends on connecting (viser waits for it).
BROWSER_CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (3.6, -6.5, 2.0),
    "fov": 0.78,
    "near": 0.01,
    "far": 1000.0,
    "image_height": 900,
    "image_width": 1400,
    "look_at": (3.6, 0.0, 0.3),
    "up_direction": (0.0, 0.0, 1.0),
}


class ProbeClient:
    """A websocket client in its own thread that records updates of one scene node.

    Args:
        url: The studio's http URL (``http://127.0.0.1:PORT``).
        node: Scene node whose position updates are counted.
    """

    def __init__(self, url: str, node: str = TRACKED_NODE):
        self.url = url.replace("http://", "ws://")
        self.node = node
        self.updates: list[tuple[float, tuple[float, ...]]] = []  # (wall time, position)
        self.bytes_received = 0
        self.windows = 0
        self.connected = threading.Event()
        self.error = ""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._main, name="probe-client", daemon=True)
        self._thread.start()
        if not self.connected.wait(20.0):
            raise RuntimeError(f"probe could not connect to {self.url}: {self.error}")

    def _main(self) -> None:
        try:
            asyncio.run(self._run())
        except Exception as err:  # reported through .error; the test checks it
            self.error = f"{type(err).__name__}: {err}"
            self.connected.set()

    async def _run(self) -> None:
        dctx = zstandard.ZstdDecompressor()
        proto = f"viser-v{viser.__version__}"
        async with websockets.connect(
            self.url, subprotocols=[proto], max_size=None, compression=None
        ) as ws:
            # viser counts a tab as connected once it reports its camera: do as a browser does.
            await ws.send(msgspec.msgpack.encode(BROWSER_CAMERA))
            self.connected.set()
            while not self._stop.is_set():
                try:
                    raw = await asyncio.wait_for(ws.recv(), timeout=0.2)
                except TimeoutError:
                    continue
                if not isinstance(raw, bytes):
                    continue
                self.bytes_received += len(raw)
                self.windows += 1
                size = int.from_bytes(raw[0:8], "little")
                csize = int.from_bytes(raw[8:16], "little")
                inner = dctx.decompress(raw[16 : 16 + csize], max_output_size=size)
                payload = msgspec.msgpack.decode(inner)
                now = time.perf_counter()
                for msg in payload.get("messages", ()):
                    if msg.get("name") != self.node:
                        continue
                    pos = _position(msg)
                    if pos is not None:
                        self.updates.append((now, pos))

    def close(self) -> None:
        """Disconnect (like closing the tab)."""
        self._stop.set()
        self._thread.join(5.0)

    def rate(self, t0: float | None = None, t1: float | None = None) -> float:
        """Pose updates per second of wall time received between t0 and t1."""
        times = [t for t, _ in self.updates if (t0 is None or t >= t0) and (t1 is None or t <= t1)]
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) / max(times[-1] - times[0], 1e-9)


def _position(msg: dict) -> tuple[float, ...] | None:
    """The position a scene-node message sets, if it sets one."""
    updates = msg.get("updates")
    if isinstance(updates, dict) and "position" in updates:
        return tuple(float(v) for v in updates["position"])
    props = msg.get("props")
    if isinstance(props, dict) and "position" in props:
        return tuple(float(v) for v in props["position"])
    if "position" in msg and isinstance(msg["position"], list | tuple):
        return tuple(float(v) for v in msg["position"])
    return None
