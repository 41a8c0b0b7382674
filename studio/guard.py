"""Who may talk to the studio: the handshake checks in front of viser's server.

Any web page the user has open can ask the browser to connect to
``ws://127.0.0.1:8080``; a DNS-rebinding page can even make its own name
resolve there. viser (1.1) checks neither, and has no hook for it, so
:func:`guarded_server` adds one check, :class:`HandshakeGuard`, in front of
viser's own HTTP handler (``process_request`` of the ``websockets`` server):

- **Host** must be the address the studio is bound to (or, bound to loopback,
  ``localhost``; bound to all interfaces, an IP literal or this machine's
  name), with the bound port: a rebinding page's own name is refused.
- **Origin**, when a browser sends one, must be the studio's own page: the same
  scheme-less ``host:port`` as the Host header. Clients that send none (scripts,
  tests) pass, as a browser page cannot omit it.
- **Token**, when bound to anything but loopback: every request needs the
  printed URL's ``?token=`` or the cookie that page sets (as Jupyter does).

Refused requests get a 403 with a one-line reason and never reach viser. The
wrap is a patch of ``websockets.asyncio.server.serve`` held only while viser
builds its server (under a lock), after which it is checked that viser did
call it: if a viser version stops doing so, the studio refuses to start
rather than run unguarded.

:class:`InputFilter` is the same kind of check one level up: a GUI update
from a tab must be a value its widget can hold (an option of a dropdown, a
finite number in a slider's range), else it is dropped before viser applies it.
It also re-sends each edited input's value to every tab once the edits settle:
viser forwards a tab's edit to the other tabs only, so a tab whose edit crossed
another tab's on the wire is left showing a value the server overwrote.
"""

from __future__ import annotations

import asyncio
import hmac
import http
import ipaddress
import math
import secrets
import socket
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")
MAX_TEXT_CHARS = 1000  # a text field's longest value a tab may send
# Quiet time after a tab's last edit of an input before its value is re-sent to every
# tab: long enough not to pull back a slider the user is still dragging, short enough
# to be unnoticed. It only decides when the re-send goes out, never what it says.
SETTLE_S = 0.1
MAX_KEPT = 1000  # refused requests and dropped updates kept for the log
_SERVE_LOCK = threading.Lock()


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the studio on this machine."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def bind_problem(host: str, port: int) -> str:
    """Why the studio could not listen on ``host`` ("" when it can, or the port is busy).

    viser retries the next port when a bind fails, whatever the cause, so a host
    that is not an address of this machine would hang it: this asks first.
    """
    try:
        infos = socket.getaddrinfo(host.strip("[]"), port, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as err:
        return f"cannot resolve {host[:80]!r}: {err}"
    for family, kind, proto, _name, address in infos:
        with socket.socket(family, kind, proto) as s:
            try:
                s.bind((address[0], 0, *address[2:]))  # any free port: only the host matters
            except OSError as err:
                return f"cannot listen on {host[:80]!r} ({address[0]}): {err.strerror or err}"
    return ""


def _split_host(value: str) -> tuple[str, int | None]:
    """("name or IP", port) of a Host header value or an Origin's netloc."""
    try:
        parts = urlsplit("//" + value)
        return (parts.hostname or "").lower(), parts.port
    except ValueError:
        return "", None


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def public_address() -> str:
    """This machine's address on its default route (no packet is sent), else its name."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: only picks the outgoing interface
            return s.getsockname()[0]
    except OSError:
        return socket.gethostname()


@dataclass
class HandshakeGuard:
    """The checks of every HTTP request and websocket handshake (see the module doc).

    Attributes:
        host: The interface bound ("127.0.0.1", "0.0.0.0", an address or a name).
        port: The port bound (set by :func:`guarded_server` once it is known).
        token: The token required (None: loopback, no token).
        refused: (path, reason) of the last ``MAX_KEPT`` requests refused, for the log
            and tests (bounded: a hostile page may knock for as long as it likes).
    """

    host: str
    port: int = 0
    token: str | None = None
    refused: deque[tuple[str, str]] = field(default_factory=lambda: deque(maxlen=MAX_KEPT))

    @property
    def cookie_name(self) -> str:
        """The token cookie (one per port: two studios on one machine keep their own)."""
        return f"cheetah-jump-token-{self.port}"

    def _host_allowed(self, name: str) -> bool:
        bound = self.host.lower().strip("[]")
        if name == bound:
            return True
        if is_loopback(bound):
            return name in LOOPBACK_NAMES
        if bound in ("0.0.0.0", "::", ""):
            # Any of this machine's addresses; of names, only its own (a rebinding page
            # reaches us under the attacker's name).
            own = {socket.gethostname().lower(), socket.getfqdn().lower(), *LOOPBACK_NAMES}
            return _is_ip(name) or name in own
        return False

    def _token_given(self, request: Request) -> bool:
        if self.token is None:
            return True
        query = parse_qs(urlsplit(request.path).query)
        given = query.get("token", [""])[0]
        if not given:
            try:
                cookie = SimpleCookie(request.headers.get("Cookie", ""))
            except CookieError:
                cookie = SimpleCookie()
            morsel = cookie.get(self.cookie_name)
            given = morsel.value if morsel is not None else ""
        return hmac.compare_digest(given.encode(), self.token.encode())

    def reason(self, request: Request) -> str:
        """Why the request is refused ("" when it passes)."""
        host_header = request.headers.get("Host", "")
        name, port = _split_host(host_header)
        if not name or port != self.port or not self._host_allowed(name):
            return f"Host {host_header[:80]!r} is not this studio's address"
        origin = request.headers.get("Origin")
        if origin is not None:
            parts = urlsplit(origin)
            try:
                same = parts.scheme in ("http", "https") and _split_host(parts.netloc) == (
                    name,
                    port,
                )
            except ValueError:
                same = False
            if not same:
                return f"Origin {origin[:80]!r} is not this studio's page"
        if not self._token_given(request):
            return "a token is required: open the URL the studio printed"
        return ""

    def check(self, request: Request) -> Response | None:
        """A 403 response for a refused request, None to let viser handle it."""
        why = self.reason(request)
        if not why:
            return None
        self.refused.append((request.path[:80], why))
        body = f"403 Forbidden: {why}\n".encode()
        headers = Headers(
            {
                "Content-Type": "text/plain; charset=utf-8",
                "Content-Length": str(len(body)),
                "Connection": "close",
            }
        )
        return Response(http.HTTPStatus.FORBIDDEN, "Forbidden", headers, body)

    def chain(self, inner: Callable[[Any, Request], Any] | None) -> Callable[[Any, Request], Any]:
        """``process_request`` for websockets: this guard, then ``inner`` (viser's)."""

        def process_request(connection: Any, request: Request) -> Any:
            refused = self.check(request)
            if refused is not None:
                return refused
            response = inner(connection, request) if inner is not None else None
            if self.token is not None and isinstance(response, Response):
                # The page was opened with the token: keep it in a cookie for the
                # websocket, which viser's client opens without the query string.
                response.headers["Set-Cookie"] = (
                    f"{self.cookie_name}={self.token}; HttpOnly; SameSite=Strict; Path=/"
                )
            return response

        return process_request


def new_token() -> str:
    """A random token for a studio bound beyond loopback."""
    return secrets.token_urlsafe(24)


def guarded_server(guard: HandshakeGuard, **kwargs: Any) -> viser.ViserServer:
    """A ``viser.ViserServer(**kwargs)`` whose every request first passes ``guard``.

    Raises:
        RuntimeError: If viser did not build its server through
            ``websockets.asyncio.server.serve`` (the guard could not be installed).
    """
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    installed: list[int] = []

    def serve(handler: Any, host: Any = None, port: Any = None, **kw: Any) -> Any:
        guard.port = int(port)  # viser tries port, port + 1, … until one binds
        installed.append(guard.port)
        kw["process_request"] = guard.chain(kw.get("process_request"))
        return original(handler, host, port, **kw)

    with _SERVE_LOCK:
        ws_server.serve = serve
        try:
            server = viser.ViserServer(**kwargs)
        finally:
            ws_server.serve = original
    if not installed:
        server.stop()
        raise RuntimeError("this viser version cannot be guarded: the studio will not start")
    guard.port = server.get_port()
    return server


# --------------------------------------------------------------------------- GUI inputs


def _finite_number(value: Any) -> bool:
    return (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def _fits_int64(value: int | float) -> bool:
    # viser casts an int input's value with int() and forwards it to the other tabs;
    # msgpack cannot encode an int past 64 bits, and the failed send closes those tabs.
    return -(2**63) <= value < 2**63


def _within(value: float, low: Any, high: Any) -> bool:
    return (low is None or value >= low) and (high is None or value <= high)


def acceptable_input(handle: Any, updates: dict[str, Any]) -> str:
    """Why a tab's update of a GUI input cannot come from the page ("" when it can).

    A browser sends what its widget can hold: a dropdown one of its options, a
    slider or number a finite value in its range, a checkbox a bool. viser (1.1)
    checks none of it and casts whatever arrives, so a hostile or broken client
    could put a value no widget shows into a panel (or raise inside viser).
    """
    impl = handle._impl
    if set(updates) - {"value"}:
        return f"a tab may only change a value, not {sorted(updates)}"
    value, current, props = updates.get("value"), impl.value, impl.props
    options = getattr(props, "options", None)
    if impl.is_button and options is not None:
        # A button group: the page sends the label of the button clicked.
        return "" if isinstance(value, str) and value in options else "not a button of the group"
    if impl.is_button:
        return "" if isinstance(value, bool) else "a button press is a bool"
    if isinstance(current, bool):
        return "" if isinstance(value, bool) else "a checkbox holds a bool"
    if isinstance(current, int | float):
        if not _finite_number(value):
            return f"a number input got {type(value).__name__}"
        if isinstance(current, int) and not _fits_int64(value):
            return "an integer input out of the 64-bit range"
        low, high = getattr(props, "min", None), getattr(props, "max", None)
        return "" if _within(float(value), low, high) else "a number out of the input's range"
    if isinstance(current, str):
        if not isinstance(value, str) or len(value) > MAX_TEXT_CHARS:
            return "a text input holds at most a short string"
        if options is not None and value not in options:
            return "a dropdown value that is not one of its options"
        return ""
    if isinstance(current, tuple):
        if not isinstance(value, list | tuple) or len(value) != len(current):
            return "a vector input of the wrong length"
        if not all(_finite_number(v) for v in value):
            return "a vector input holds non-numbers"
        low, high = getattr(props, "min", None), getattr(props, "max", None)
        for k, v in enumerate(value):
            lo = low[k] if isinstance(low, tuple | list) else low
            hi = high[k] if isinstance(high, tuple | list) else high
            if not _within(float(v), lo, hi):
                return "a vector component out of the input's range"
        return ""
    return ""


@dataclass
class InputFilter:
    """Drops impossible GUI updates; re-sends each edited input's value to every tab.

    An update no page could send (see :func:`acceptable_input`) is dropped. Once
    an input's edits settle, its value is re-sent to every tab, the editing one too.

    Attributes:
        dropped: (widget label, reason) of the last ``MAX_KEPT`` dropped updates.
        settle_s: Quiet time after an input's last edit before its value is re-sent.
        resent: How many re-sends went out.
    """

    dropped: deque[tuple[str, str]] = field(default_factory=lambda: deque(maxlen=MAX_KEPT))
    settle_s: float = SETTLE_S
    resent: int = 0
    _pending: dict[str, asyncio.TimerHandle] = field(default_factory=dict, repr=False)

    def install(self, server: viser.ViserServer) -> None:
        """Put the check in front of viser's handler of GUI updates.

        Raises:
            RuntimeError: If viser's handler is not where viser 1.1 keeps it.
        """
        from viser._messages import GuiUpdateMessage

        gui = server.gui
        handlers = server._websock_server._incoming_handlers.get(GuiUpdateMessage, [])
        original = gui._handle_gui_updates
        if original not in handlers:
            raise RuntimeError("this viser version cannot be guarded: the studio will not start")

        async def checked(client_id: Any, message: Any) -> None:
            handle = gui._gui_input_handle_from_uuid.get(message.uuid)
            if handle is not None and isinstance(message.updates, dict):
                why = acceptable_input(handle, message.updates)
                if why:
                    label = str(getattr(handle._impl, "label", message.uuid))[:40]
                    self.dropped.append((label, why))
                    return
            await original(client_id, message)
            if handle is not None and not handle._impl.is_button:
                self._settle(handle)

        handlers[handlers.index(original)] = checked

    def _settle(self, handle: Any) -> None:
        """(Re)arm the re-send of ``handle``'s value for ``settle_s`` after this edit.

        Runs on viser's event loop, as do its handler and the timer, so the
        re-send is queued after the forward of every edit handled before it: the
        last message every tab gets for the input is the server's value.
        """
        uuid = handle._impl.uuid
        pending = self._pending.pop(uuid, None)
        if pending is not None:
            pending.cancel()
        loop = asyncio.get_running_loop()
        self._pending[uuid] = loop.call_later(self.settle_s, self._resend, handle)

    def _resend(self, handle: Any) -> None:
        """Send the server's value of ``handle`` to every tab, the editing one too."""
        from viser._messages import GuiUpdateMessage

        impl = handle._impl
        self._pending.pop(impl.uuid, None)
        if impl.removed:
            return
        # Not ``handle.value = ...``: viser's setter skips a value equal to its own.
        impl.gui_api._websock_interface.queue_message(
            GuiUpdateMessage(impl.uuid, {"value": impl.value})
        )
        self.resent += 1
