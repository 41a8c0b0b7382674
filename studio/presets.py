"""Save the studio's whole parameter set to a TOML file and load it back, validated.

The file mirrors :class:`~studio.settings.StudioSettings`: one table per
panel, keys named after the dataclass fields, numbers in SI units. Loading
rebuilds the frozen dataclasses, so every value goes through the same
validation as a GUI edit; any problem (bad TOML, unknown key, value out of
range) raises :class:`PresetError` with a message naming it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from studio.settings import StudioSettings

HEADER = "# Cheetah Jump Studio preset (SI units; see studio/settings.py for each field)\n"


class PresetError(ValueError):
    """A preset file that cannot be read or does not hold a valid parameter set."""


# --------------------------------------------------------------------------- to TOML


def _plain(value: Any) -> Any:
    """Dataclasses → dicts, tuples → lists, None dropped (recursively)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if getattr(value, f.name) is not None
        }
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a valid TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_scalar(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def _is_table_list(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _write_table(lines: list[str], table: dict[str, Any], path: tuple[str, ...]) -> None:
    subtables, arrays = [], []
    for key, value in table.items():
        if isinstance(value, dict):
            subtables.append((key, value))
        elif _is_table_list(value):
            arrays.append((key, value))
        else:
            lines.append(f"{key} = {_scalar(value)}")
    for key, value in subtables:
        lines.append(f"\n[{'.'.join((*path, key))}]")
        _write_table(lines, value, (*path, key))
    for key, items in arrays:
        for item in items:
            lines.append(f"\n[[{'.'.join((*path, key))}]]")
            _write_table(lines, item, (*path, key))


def to_toml(settings: StudioSettings) -> str:
    """The parameter set as TOML text."""
    lines: list[str] = []
    _write_table(lines, _plain(settings), ())
    return HEADER + "\n".join(lines).lstrip("\n") + "\n"


def save_preset(settings: StudioSettings, path: str | Path) -> Path:
    """Write the parameter set to a TOML file (parent folders are created)."""
    path = Path(path).expanduser()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_toml(settings), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- from TOML


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _build(default: Any, data: Any, where: str) -> Any:
    """Rebuild a dataclass like ``default`` from TOML data, validating every field."""
    cls = type(default)
    if not isinstance(data, dict):
        raise PresetError(f"{where} must be a table, got {data!r}")
    names = {f.name for f in dataclasses.fields(default)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise PresetError(f"unknown key(s) in {where}: {', '.join(unknown)}")
    kwargs = {}
    for name, value in data.items():
        current = getattr(default, name)
        key = f"{where}.{name}" if where else name
        if dataclasses.is_dataclass(current):
            kwargs[name] = _build(current, value, key)
        elif (
            isinstance(current, tuple)
            and current
            and dataclasses.is_dataclass(current[0])
            and isinstance(value, list)
        ):
            kwargs[name] = tuple(
                _build(current[0], item, f"{key}[{k}]") for k, item in enumerate(value)
            )
        elif current is None:
            continue  # that part of the planner is not available on this install
        else:
            kwargs[name] = _tuples(value)
    try:
        return cls(
            **{**{f.name: getattr(default, f.name) for f in dataclasses.fields(default)}, **kwargs}
        )
    except (TypeError, ValueError) as err:
        raise PresetError(f"{where or 'preset'}: {err}") from None


def from_toml(text: str) -> StudioSettings:
    """Parse and validate a preset.

    Keys left out keep their paper defaults.

    Raises:
        PresetError: On malformed TOML, unknown keys or invalid values.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise PresetError(f"not valid TOML: {err}") from None
    return _build(StudioSettings(), data, "")


def load_preset(path: str | Path) -> StudioSettings:
    """Read and validate a preset file.

    Raises:
        PresetError: If the file cannot be read or is not a valid preset.
    """
    path = Path(path).expanduser()
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise PresetError(f"cannot read {path}: {err}") from None
    return from_toml(text)
