"""Broken files never lie: a corpus of damaged runs and presets, each refused with a reason.

Every damaged ``.npz`` or TOML must raise the loader's own error (a
ValueError with a message), never ``BadZipFile``, ``zlib.error``,
``KeyError``, ``IndexError`` or ``RecursionError``, and a refused load leaves
the runner's last run as it was. Loading decompresses each array once.
"""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from run_files import SHAPE, synthetic_record

from studio.datafiles import DataFolder
from studio.presets import PresetError, from_toml, load_named, to_toml
from studio.runner import LiveRunner, RunFileError, parse_run, run_bytes
from studio.settings import StudioSettings

GOOD = run_bytes(synthetic_record())


def _arrays(raw: bytes = GOOD) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(raw), allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _pack(arrays: dict[str, np.ndarray]) -> bytes:
    out = io.BytesIO()
    np.savez_compressed(out, **arrays)
    return out.getvalue()


def _with(key: str, value: np.ndarray | None) -> bytes:
    arrays = _arrays()
    if value is None:
        del arrays[key]
    else:
        arrays[key] = value
    return _pack(arrays)


def _with_meta(edit) -> bytes:
    arrays = _arrays()
    meta = json.loads(str(arrays["meta"]))
    edit(meta)
    arrays["meta"] = np.array(json.dumps(meta))
    return _pack(arrays)


def _bomb() -> bytes:
    """An .npz whose qpos header claims 10¹² floats in a few bytes."""
    arrays = _arrays()
    del arrays["qpos"]
    out = io.BytesIO(_pack(arrays))
    npy = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        npy, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    with zipfile.ZipFile(out, "a", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("qpos.npy", npy.getvalue() + b"\0" * 64)
    return out.getvalue()


def _pickled() -> bytes:
    arrays = _arrays()
    arrays["qpos"] = np.array([{"a": 1}], dtype=object)
    out = io.BytesIO()
    np.savez(out, **arrays)  # allow_pickle is the writer's default
    return out.getvalue()


n = len(synthetic_record().frames)
CORPUS = {
    "empty": b"",
    "not a zip": b"cheetah" * 50,
    "truncated 10%": GOOD[: len(GOOD) // 10],
    "truncated 50%": GOOD[: len(GOOD) // 2],
    "truncated 1 byte": GOOD[:-1],
    "missing qpos": _with("qpos", None),
    "missing meta": _with("meta", None),
    "qpos too wide": _with("qpos", np.zeros((n, SHAPE.nq + 1))),
    "qpos one frame short": _with("qpos", np.zeros((n - 1, SHAPE.nq))),
    "qpos 1-D": _with("qpos", np.zeros(n * SHAPE.nq)),
    "qpos text": _with("qpos", np.full((n, SHAPE.nq), "x")),
    "xpos wrong bodies": _with("xpos", np.zeros((n, len(SHAPE.body_names) + 1, 3))),
    "com NaN": _with("com", np.full((n, 4), np.nan)),
    "scan index out of range": _with("scan_index", np.full(n, 99)),
    "jump index out of range": _with("jump_index", np.full(n, 7)),
    "scan lengths lie": _with("scan_lengths", np.array([541, 541, 600])),
    "times backwards": _with("time_s", np.linspace(1.0, 0.0, n)),
    "no frames": _pack({**_arrays(), "time_s": np.zeros(0)}),
    "meta not JSON": _with("meta", np.array("{not json")),
    "meta a list": _with("meta", np.array("[1, 2]")),
    "meta nested 100000 deep": _with("meta", np.array("[" * 100000 + "]" * 100000)),
    "meta numbers": _with("meta", np.arange(3.0)),
    "wrong format": _with_meta(lambda m: m.update(format="other/2")),
    "settings not TOML": _with_meta(lambda m: m.update(settings_toml="[robot")),
    "settings invalid": _with_meta(lambda m: m.update(settings_toml="[robot]\nspeed_mps = 99")),
    "modes short": _with_meta(lambda m: m.update(modes=m["modes"][:-1])),
    "body names foreign": _with_meta(lambda m: m.update(body_names=["a"] * len(m["body_names"]))),
    "stride time text": _with_meta(lambda m: m["strides"][0].update(time_s="soon")),
    "summary outcome number": _with_meta(lambda m: m["summary"].update(outcome=3)),
    "summary obstacle missing": _with_meta(lambda m: m["summary"].update(obstacles=[{}])),
    "changes malformed": _with_meta(lambda m: m.update(changes=[[1.0]])),
    "course index out of range": _with_meta(lambda m: m.update(course_index=[5] * n)),
    "jump times decreasing": _with_meta(lambda m: m["jumps"][0].update(t=[0.3, 0.2, 0.1])),
    "x offset text": _with_meta(lambda m: m.update(x_offset_m="far")),
    "array header bomb": _bomb(),
    "pickled object array": _pickled(),
}


def test_the_good_file_loads():
    rec = parse_run(GOOD, SHAPE)
    assert len(rec.frames) == n and rec.summary["outcome"] == "cleared"


@pytest.mark.parametrize("case", sorted(CORPUS))
def test_broken_runs_are_refused_with_a_reason(case):
    with pytest.raises(RunFileError) as info:
        parse_run(CORPUS[case], SHAPE)
    assert str(info.value)


@pytest.mark.parametrize("stride", [97, 331])
def test_bit_flips_load_or_are_refused(stride):
    """Each single-bit flip (every ``stride``-th byte) gives a run or a RunFileError."""
    refused = 0
    for pos in range(0, len(GOOD), stride):
        flipped = bytearray(GOOD)
        flipped[pos] ^= 0x10
        try:
            rec = parse_run(bytes(flipped), SHAPE)
        except RunFileError:
            refused += 1
            continue
        assert len(rec.frames) == n  # a flip the format does not notice (a zip timestamp)
    assert refused > 0


def test_loading_reads_each_array_once(monkeypatch):
    """Linear in the run's length: the member reads do not grow with the frames."""
    opened: list[str] = []
    real_open = zipfile.ZipFile.open

    def counting_open(self, name, *args, **kwargs):
        opened.append(name if isinstance(name, str) else name.filename)
        return real_open(self, name, *args, **kwargs)

    files = [run_bytes(synthetic_record(frames)) for frames in (20, 400)]
    monkeypatch.setattr(zipfile.ZipFile, "open", counting_open)
    counts = []
    for raw in files:
        opened.clear()
        parse_run(raw, SHAPE)
        counts.append(len(opened))
    assert counts[0] == counts[1]
    assert max(opened.count(m) for m in set(opened)) <= 2  # header check + read


def test_a_refused_load_keeps_the_last_run(tmp_path):
    folder = DataFolder(tmp_path)
    runner = LiveRunner(StudioSettings)
    folder.write_bytes("good", ".npz", GOOD)
    before = runner.load_from(folder, "good")
    for k, case in enumerate(("truncated 50%", "qpos too wide", "meta nested 100000 deep")):
        folder.write_bytes(f"bad{k}", ".npz", CORPUS[case])
        with pytest.raises(ValueError, match="not a saved studio run"):
            runner.load_from(folder, f"bad{k}")
        assert runner.record is before


TOML_CORPUS = {
    "deep arrays": "a = " + "[" * 5000 + "]" * 5000,
    "deep inline tables": "a = " + "{b = " * 3000 + "1" + "}" * 3000,
    "too large": "# " + "x" * (1 << 20) + "\n",
    "bool for a number": "[robot]\nspeed_mps = true",
    "string for a number": '[robot]\nspeed_mps = "2.4"',
    "table for a number": "[robot.speed_mps]\nx = 1",
    "huge float": "[robot]\nspeed_mps = 1e400",
    "nan": "[robot]\nspeed_mps = nan",
    "list of tables for a table": "[[robot]]\nspeed_mps = 2.0",
    "obstacle list of numbers": "[obstacles]\nobstacles = [1, 2]",
    "unknown keys": "\n".join(f"k{i} = 1" for i in range(50)),
    "control characters": '"\\u0007bell" = 1',
    "nul byte": "a = 1\0",
    "integer seed huge": "[lidar]\nseed = 99999999999999999999",
}


@pytest.mark.parametrize("case", sorted(TOML_CORPUS))
def test_broken_presets_are_refused_with_a_reason(case):
    with pytest.raises(PresetError) as info:
        from_toml(TOML_CORPUS[case])
    assert 0 < len(str(info.value)) < 600  # a reason, not the file echoed back


def test_unknown_keys_are_not_all_echoed():
    with pytest.raises(PresetError) as info:
        from_toml(TOML_CORPUS["unknown keys"])
    assert "and 45 more" in str(info.value) and "k49" not in str(info.value)


def test_a_preset_round_trips_through_the_folder(tmp_path):
    folder = DataFolder(tmp_path)
    folder.write_bytes("p", ".toml", to_toml(StudioSettings()).encode())
    assert load_named(folder, "p") == StudioSettings()
    folder.write_bytes("bin", ".toml", b"\xff\xfe\x00")
    with pytest.raises(PresetError, match="UTF-8"):
        load_named(folder, "bin")
