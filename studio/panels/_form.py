"""A form generated from a frozen dataclass: one widget per field, by the field's type.

Used for parameter sets whose fields belong to another part of the planner
(``JumpParams``, ``PerceptionParams``): the form follows their definition
instead of copying it. Labels and dropdown choices can be given per field;
hints come from the dataclass's "Attributes:" docstring.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from collections.abc import Callable
from typing import Any

import viser


def attribute_docs(cls: type) -> dict[str, str]:
    """Field descriptions from a Google-style "Attributes:" docstring section."""
    doc = cls.__doc__ or ""
    out: dict[str, str] = {}
    section = doc.split("Attributes:", 1)
    if len(section) < 2:
        return out
    current = None
    for line in section[1].splitlines():
        m = re.match(r"^\s{4,8}(\w+)(?: \([^)]*\))?:\s*(.*)$", line)
        if m:
            current = m.group(1)
            out[current] = m.group(2).strip()
        elif current and line.strip():
            out[current] += " " + line.strip()
        elif not line.strip() and current:
            current = None
    return out


def _optional_float(annotation: Any) -> bool:
    """Whether a type hint is ``float | None`` (or Optional[float])."""
    args = typing.get_args(annotation)
    return type(None) in args and float in args


def _step(value: float) -> float:
    if value == 0.0:
        return 0.01
    return 10.0 ** math.floor(math.log10(abs(value)) - 1)


class DataclassForm:
    """Widgets for every field of a dataclass instance (nested dataclasses as folders).

    Args:
        gui: The viser GUI API to add the widgets to (inside the caller's folder).
        instance: The default (and initial) value; its type is the form's type.
        on_update: Called after any widget changes.
        labels: Optional display labels per field name.
        choices: Optional dropdown options per (string) field name.
        exclude: Fields without a widget (they keep their value).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        instance: Any,
        on_update: Callable[[Any], None],
        labels: dict[str, str] | None = None,
        choices: dict[str, tuple[str, ...]] | None = None,
        exclude: tuple[str, ...] = (),
    ):
        self._cls = type(instance)
        self._widgets: dict[str, Any] = {}
        self._kinds: dict[str, str] = {}
        labels = labels or {}
        choices = choices or {}
        docs = attribute_docs(self._cls)
        try:
            hints = typing.get_type_hints(self._cls)
        except Exception:  # unresolvable annotations: fall back to the values' types
            hints = {}
        for f in dataclasses.fields(instance):
            if f.name in exclude:
                continue
            value = getattr(instance, f.name)
            label = labels.get(f.name, f.name)
            hint = docs.get(f.name) or None
            if _optional_float(hints.get(f.name)):
                # An optional number: empty means "None" (the documented automatic value).
                # By its type, not its value now: a number field could not show a preset's
                # None (the paper's Table I reset failed after the robot's defaults).
                widget = gui.add_text(
                    label,
                    initial_value="auto" if value is None else f"{float(value):g}",
                    hint=(hint or "") + " (auto: the documented default)",
                )
                self._widgets[f.name], self._kinds[f.name] = widget, "optfloat"
                widget.on_update(on_update)
                continue
            widget, kind = self._make(gui, f.name, label, value, hint, on_update, labels, choices)
            if widget is None:
                continue
            self._widgets[f.name] = widget
            self._kinds[f.name] = kind
            if kind != "form":
                widget.on_update(on_update)

    def _make(self, gui, name, label, value, hint, on_update, labels, choices):
        if dataclasses.is_dataclass(value):
            with gui.add_folder(label, expand_by_default=False):
                return DataclassForm(gui, value, on_update, labels, choices), "form"
        if isinstance(value, bool):
            return gui.add_checkbox(label, initial_value=value, hint=hint), "bool"
        if isinstance(value, int):
            return gui.add_number(label, initial_value=value, step=1, hint=hint), "int"
        if isinstance(value, float):
            return gui.add_number(label, initial_value=value, step=_step(value), hint=hint), "float"
        if isinstance(value, str):
            if name in choices:
                opts = tuple(choices[name])
                if value not in opts:
                    opts = (value, *opts)
                return gui.add_dropdown(label, options=opts, initial_value=value, hint=hint), "str"
            return gui.add_text(label, initial_value=value, hint=hint), "str"
        if isinstance(value, tuple) and all(isinstance(v, int | float) for v in value):
            if len(value) == 2:
                step = _step(max(abs(float(v)) for v in value) or 1.0)
                return gui.add_vector2(label, initial_value=value, step=step, hint=hint), "vec"
            if len(value) == 3:
                step = _step(max(abs(float(v)) for v in value) or 1.0)
                return gui.add_vector3(label, initial_value=value, step=step, hint=hint), "vec"
            text = ", ".join(f"{float(v):g}" for v in value)
            return gui.add_text(label, initial_value=text, hint=hint), "list"
        return None, ""  # not editable here (kept at its current value)

    def read(self, current: Any) -> Any:
        """A new instance from the widgets (fields without a widget keep ``current``'s value).

        Raises:
            ValueError: If a widget holds text that is not a number list, or the
                dataclass's validation rejects a value.
        """
        kwargs = {}
        for name, widget in self._widgets.items():
            kind = self._kinds[name]
            if kind == "form":
                if getattr(current, name) is not None:
                    kwargs[name] = widget.read(getattr(current, name))
            elif kind == "list":
                try:
                    kwargs[name] = tuple(
                        float(v)
                        for v in str(widget.value).replace(";", ",").split(",")
                        if v.strip()
                    )
                except ValueError:
                    raise ValueError(f"{name} must be numbers separated by commas") from None
            elif kind == "vec":
                kwargs[name] = tuple(float(v) for v in widget.value)
            elif kind == "optfloat":
                text = str(widget.value).strip()
                try:
                    kwargs[name] = None if text.lower() in ("", "auto", "none") else float(text)
                except ValueError:
                    raise ValueError(f"{name} must be a number or 'auto', got {text!r}") from None
            elif kind == "int":
                kwargs[name] = round(float(widget.value))
            else:
                kwargs[name] = widget.value
        return dataclasses.replace(current, **kwargs)

    def write(self, instance: Any) -> None:
        """Show an instance's values in the widgets."""
        for name, widget in self._widgets.items():
            value = getattr(instance, name)
            kind = self._kinds[name]
            if kind == "form":
                if value is not None:
                    widget.write(value)
            elif kind == "list":
                widget.value = ", ".join(f"{float(v):g}" for v in value)
            elif kind == "optfloat":
                widget.value = "auto" if value is None else f"{float(value):g}"
            elif kind == "form" and value is None:
                continue
            else:
                widget.value = value
