"""Shared machinery of the panels: validated reads, muted writes, an error line.

viser runs widget callbacks on a thread pool, so two tabs editing at once run
``_changed`` concurrently. Each panel serialises its read of the widgets, the
update of its parameters and the change notification under one lock: the
callback that runs last reads the widgets after the last edit, so what the
server plans with is what every tab shows.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

import viser

P = TypeVar("P")


class Panel(Generic[P]):
    """A GUI panel that turns its widgets into one frozen parameter object.

    Subclasses build their widgets in ``__init__`` (calling ``_add_message``
    once), implement ``_read`` (widgets → parameters, may raise ValueError)
    and ``_write`` (parameters → widgets), and hook ``self._changed`` to
    every widget's ``on_update``.

    ``on_change`` is called with the panel's lock held: it must not wait for
    another panel's callback (reading ``params`` is fine: it takes no lock).
    """

    def __init__(self, params: P, on_change: Callable[[], None]):
        # Re-entrant: setting a widget from a callback may run that widget's callback.
        self._lock = threading.RLock()
        self._params = params
        self._on_change = on_change
        self._muted = False
        self._message: viser.GuiMarkdownHandle | None = None

    @property
    def params(self) -> P:
        """The panel's current (last valid) parameters."""
        return self._params

    @property
    def error(self) -> str:
        """The message of the last rejected edit, or "" when the widgets are valid."""
        return self._error_text

    _error_text = ""

    def set_params(self, params: P) -> None:
        """Show ``params`` in the widgets without emitting a change per widget."""
        with self._lock:
            self._muted = True
            try:
                self._write(params)
            finally:
                self._muted = False
            self._params = params
            self._show_error("")

    def _add_message(self, gui: viser.GuiApi) -> None:
        self._message = gui.add_markdown("", visible=False)

    def _show_error(self, text: str) -> None:
        self._error_text = text
        if self._message is not None:
            self._message.content = f"**⚠ not applied:** {text}" if text else ""
            self._message.visible = bool(text)

    def _changed(self, _event: object = None) -> None:
        with self._lock:
            if self._muted:
                return
            try:
                params = self._read()
            except ValueError as err:
                self._show_error(str(err))
                return
            self._show_error("")
            if params != self._params:
                self._params = params
                self._on_change()

    def _read(self) -> P:  # pragma: no cover - abstract
        raise NotImplementedError

    def _write(self, params: P) -> None:  # pragma: no cover - abstract
        raise NotImplementedError
