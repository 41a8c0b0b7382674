"""Save the studio's whole parameter set to a TOML file and load it back, validated.

The file mirrors :class:`~studio.settings.StudioSettings`: one table per
panel, keys named after the dataclass fields, numbers in SI units. Loading
rebuilds the frozen dataclasses, so every value goes through the same
validation as a GUI edit; any problem (bad TOML, unknown key, value out of
range, a file too large or nested too deep) raises :class:`PresetError` with
a message naming it; messages quote at most a few short pieces of the file.
The studio's panel reads and writes presets only inside its data folder
(:class:`~studio.datafiles.DataFolder`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from pathlib import Path
from typing import Any

from studio.datafiles import DataFileError, DataFolder, read_regular_file
from studio.settings import StudioSettings

SUFFIX = ".toml"
MAX_PRESET_BYTES = 1 << 20  # a full preset is ~3 kB
MAX_UNKNOWN_SHOWN = 5  # unknown keys named in a message (a foreign file is not echoed)
HEADER = "# Cheetah Jump Studio preset (SI units; see studio/settings.py for each field)\n"


class PresetError(ValueError):
    """A preset file that cannot be read or does not hold a valid parameter set."""


def _short(value: Any, limit: int = 40) -> str:
    """A value (or a printable key as it is) for a message, cut to ``limit`` characters."""
    text = value if isinstance(value, str) and value.isprintable() else repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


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
    """Write the parameter set to a TOML file (for scripts; the studio uses ``save_named``).

    Raises:
        OSError: If the file cannot be written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(to_toml(settings), encoding="utf-8")
    return path


def save_named(settings: StudioSettings, folder: DataFolder, name: str) -> Path:
    """Write the parameter set as ``name`` (``.toml`` added) in the data folder.

    Raises:
        PresetError: On a name that is not a plain file name, or a failed write.
    """
    try:
        return folder.write_bytes(name, SUFFIX, to_toml(settings).encode("utf-8"))
    except DataFileError as err:
        raise PresetError(str(err)) from None


# --------------------------------------------------------------------------- from TOML


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _build(default: Any, data: Any, where: str) -> Any:
    """Rebuild a dataclass like ``default`` from TOML data, validating every field."""
    cls = type(default)
    if not isinstance(data, dict):
        shown = _short(repr(data) if isinstance(data, str) else data)
        raise PresetError(f"{where or 'the preset'} must be a table, got {shown}")
    names = {f.name for f in dataclasses.fields(default)}
    unknown = sorted(set(data) - names)
    if unknown:
        shown = ", ".join(_short(k, 30) for k in unknown[:MAX_UNKNOWN_SHOWN])
        extra = len(unknown) - MAX_UNKNOWN_SHOWN
        more = f" and {extra} more" if extra > 0 else ""
        raise PresetError(f"unknown key(s) in {where or 'the preset'}: {shown}{more}")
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
        else:
            kwargs[name] = _tuples(value)
    try:
        return cls(
            **{**{f.name: getattr(default, f.name) for f in dataclasses.fields(default)}, **kwargs}
        )
    except (TypeError, ValueError, OverflowError) as err:
        text = str(err)
        text = text if len(text) <= 200 else text[:199] + "…"
        raise PresetError(f"{where or 'preset'}: {text}") from None


def from_toml(text: str) -> StudioSettings:
    """Parse and validate a preset.

    Keys left out keep their paper defaults.

    Raises:
        PresetError: On malformed TOML, unknown keys or invalid values.
    """
    if not isinstance(text, str):
        raise PresetError(f"a preset is text, got {type(text).__name__}")
    if len(text) > MAX_PRESET_BYTES:
        raise PresetError(f"a preset has at most {MAX_PRESET_BYTES} characters")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise PresetError(f"not valid TOML: {err}") from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise PresetError("not valid TOML: nested too deep") from None
    try:
        return _build(StudioSettings(), data, "")
    except RecursionError:
        raise PresetError("the preset is nested too deep") from None


def _decode(raw: bytes, name: str) -> str:
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise PresetError(f"cannot read {name}: not UTF-8 text ({err.reason})") from None


def load_preset(path: str | Path) -> StudioSettings:
    """Read and validate a preset file (for scripts; the studio uses ``load_named``).

    Raises:
        PresetError: If the file cannot be read (missing, not a regular file, over
            ``MAX_PRESET_BYTES``) or is not a valid preset.
    """
    try:
        raw = read_regular_file(path, MAX_PRESET_BYTES)
    except DataFileError as err:
        raise PresetError(f"cannot read {err}") from None
    return from_toml(_decode(raw, Path(path).name))


def load_named(folder: DataFolder, name: str) -> StudioSettings:
    """Read and validate the preset ``name`` (``.toml`` added) of the data folder.

    Raises:
        PresetError: On a bad name, a refused or unreadable file, or an invalid preset.
    """
    try:
        raw = folder.read_bytes(name, SUFFIX, MAX_PRESET_BYTES)
    except DataFileError as err:
        raise PresetError(f"cannot read {err}") from None
    return from_toml(_decode(raw, name))
