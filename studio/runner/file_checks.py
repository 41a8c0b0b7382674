"""The checks a run file passes before it is loaded: nothing untrusted is believed.

Every array's size is checked before it is allocated, and its shape, type and
values before it is used; the description's fields are checked by type. Each
check raises :class:`RunFileError` saying what is wrong.
"""

from __future__ import annotations

import io
import math
import zipfile
from typing import Any

import numpy as np

# Bounds on a run file: a 10 000-frame run (100 s of sim) is ~10 MB packed, ~40 MB unpacked.
MAX_RUN_BYTES = 256 << 20
MAX_RUN_UNPACKED_BYTES = 1 << 30
MAX_RUN_MEMBERS = 64 + 3 * 1000  # the frame arrays and three per planned jump


class RunFileError(ValueError):
    """A file that is not a readable saved run; the message says what is wrong."""


def npz_arrays(raw: bytes) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` file, each decompressed once, sizes checked first.

    The zip directory and each array's header are checked before anything is
    allocated: a header claiming more data than its member holds, more members
    than a run has, or more than ``MAX_RUN_UNPACKED_BYTES`` in all is refused.
    """
    try:
        zf = zipfile.ZipFile(io.BytesIO(raw))
    except zipfile.BadZipFile as err:
        raise RunFileError(f"not an .npz file ({err})") from None
    infos = zf.infolist()
    if len(infos) > MAX_RUN_MEMBERS:
        raise RunFileError(f"{len(infos)} arrays, more than a run has")
    if sum(i.file_size for i in infos) > MAX_RUN_UNPACKED_BYTES:
        raise RunFileError(f"unpacks to more than {MAX_RUN_UNPACKED_BYTES} bytes")
    arrays: dict[str, np.ndarray] = {}
    for info in infos:
        key = info.filename.removesuffix(".npy")
        with zf.open(info) as fp:
            version = np.lib.format.read_magic(fp)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fp)
            else:
                shape, _, dtype = np.lib.format.read_array_header_2_0(fp)
            if dtype.hasobject:
                raise RunFileError(f"{key}: object arrays are never loaded")
            if math.prod(shape) * dtype.itemsize > info.file_size:
                raise RunFileError(f"{key}: its header claims more data than it holds")
        with zf.open(info) as fp:
            arrays[key] = np.lib.format.read_array(fp, allow_pickle=False)
    return arrays


def checked_array(
    arrays: dict[str, np.ndarray], key: str, shape: tuple, kind: str = "f"
) -> np.ndarray:
    """``arrays[key]``, checked: its shape (None: any length) and dtype kind, finite floats."""
    if key not in arrays:
        raise RunFileError(f"the array {key!r} is missing")
    a = arrays[key]
    if a.ndim != len(shape) or any(
        w is not None and s != w for s, w in zip(a.shape, shape, strict=True)
    ):
        want = "(" + ", ".join("n" if w is None else str(w) for w in shape) + ")"
        raise RunFileError(f"{key} has shape {a.shape}, expected {want}")
    kinds, name = {"f": ("fiu", "numbers"), "i": ("iu", "integers"), "b": ("b", "booleans")}[kind]
    if a.dtype.kind not in kinds:
        raise RunFileError(f"{key} holds {a.dtype}, expected {name}")
    if kind == "f":
        a = a.astype(float, copy=False)
        if not np.all(np.isfinite(a)):
            raise RunFileError(f"{key} holds NaN or infinite values")
    return a


def checked_index(a: np.ndarray, key: str, size: int) -> np.ndarray:
    """``a``, whose entries index ``size`` entries (-1: none)."""
    if a.size and (a.min() < -1 or a.max() >= size):
        raise RunFileError(f"{key} points outside its {size} entries")
    return a


def meta_field(meta: dict, key: str, types: type | tuple[type, ...], default: Any = ...) -> Any:
    """``meta[key]`` of one of ``types`` (a bool only when asked for); ``default`` if absent."""
    if key not in meta:
        if default is ...:
            raise RunFileError(f"the run's description has no {key!r}")
        return default
    value = meta[key]
    if not isinstance(value, types) or (isinstance(value, bool) and bool not in _tuple(types)):
        raise RunFileError(f"{key} has the wrong type ({type(value).__name__})")
    return value


def _tuple(types: type | tuple[type, ...]) -> tuple[type, ...]:
    return types if isinstance(types, tuple) else (types,)


def number(value: Any, key: str) -> float:
    """``value`` as a finite float (never a bool)."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RunFileError(f"{key} must be a finite number, got {brief(value)}")
    return float(value)


def brief(value: Any) -> str:
    """``value``'s repr, cut to 40 characters for an error message."""
    text = repr(value)
    return text if len(text) <= 40 else text[:39] + "…"


def _check_plain(value: Any, key: str) -> None:
    """A stride log entry or outcome summary: JSON of finite numbers, text, lists, dicts."""
    if value is None or isinstance(value, bool | str):
        return
    if isinstance(value, int | float):
        number(value, key)
    elif isinstance(value, list):
        for v in value:
            _check_plain(v, key)
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_plain(v, f"{key}.{k}")
    else:
        raise RunFileError(f"{key} holds {type(value).__name__}")


def check_summary(summary: Any) -> None:
    """The outcome as the banner reads it (``banner_html``)."""
    if summary is None:
        return
    if not isinstance(summary, dict):
        raise RunFileError("the summary is not a table")
    _check_plain(summary, "summary")
    for key in ("outcome", "reason"):
        if not isinstance(summary.get(key, ""), str):
            raise RunFileError(f"summary.{key} is not text")
    obstacles = summary.get("obstacles", [])
    if not isinstance(obstacles, list):
        raise RunFileError("summary.obstacles is not a list")
    for ob in obstacles:
        if not isinstance(ob, dict) or not isinstance(ob.get("obstacle"), dict):
            raise RunFileError("summary.obstacles holds an entry without its obstacle")
        for key in ("height_m", "distance_m"):
            number(ob["obstacle"].get(key), f"summary.obstacles[].obstacle.{key}")
        if not all(isinstance(g, str) for g in ob.get("contact_geoms", []) or []):
            raise RunFileError("summary.obstacles[].contact_geoms is not a list of names")
    if not isinstance(summary.get("jump_solve_times_s") or [], list):
        raise RunFileError("summary.jump_solve_times_s is not a list")


def check_strides(strides: list) -> list[dict]:
    """The stride log of a file: tables of plain values with an index and a time."""
    for e in strides:
        if not isinstance(e, dict):
            raise RunFileError("a stride log entry is not a table")
        _check_plain(e, "strides[]")
        number(e.get("index"), "strides[].index")
        number(e.get("time_s"), "strides[].time_s")
    return strides
