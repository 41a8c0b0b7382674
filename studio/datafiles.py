"""The studio's data folder: the one place where the studio reads and writes files.

Every file field of the GUI takes a *name* (``light-board``, ``run 3.npz``),
never a path: :class:`DataFolder` turns it into a file directly inside the
folder, and refuses anything else with a :class:`DataFileError` that says why:

- names with a folder separator, ``..``, a leading dot, control characters or
  more than 64 characters;
- a symlink whose target is outside the folder;
- anything that is not a regular file (device, FIFO, socket, folder): it is
  opened non-blocking and checked with ``fstat`` before a byte is read, so a
  FIFO cannot hang a GUI callback and ``/dev/zero`` cannot fill the memory;
- files larger than the caller's bound (reads stop at the bound either way).

Writes go to a temporary file in the folder, then replace the target, so a
crash mid-write never leaves half a preset, and a symlink at the target is
replaced rather than followed. :func:`read_regular_file` is the same bounded,
non-blocking read for callers that were given a path by code (tests, scripts).
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
from pathlib import Path

DEFAULT_DATA_DIR = "cheetah-jump-data"
MAX_NAME_CHARS = 64
MAX_LISTED = 200  # files shown in a dropdown, newest first

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9 _.+\-]*")


class DataFileError(ValueError):
    """A name that is not a file of the data folder, or a file that may not be read."""


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def read_regular_file(path: str | Path, max_bytes: int, *, follow_links: bool = True) -> bytes:
    """Read a whole regular file of at most ``max_bytes`` bytes.

    Args:
        path: The file.
        max_bytes: Refuse larger files (and never read more than this, even if the
            file grows while it is read).
        follow_links: False: refuse a symlink as the last path component.

    Raises:
        DataFileError: If it is missing, not a regular file, too large or unreadable.
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not follow_links:
        flags |= os.O_NOFOLLOW
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise DataFileError(f"{Path(path).name}: no such file") from None
    except OSError as err:
        try:  # say what it is when that is why (a socket cannot be opened at all)
            mode = os.stat(path, follow_symlinks=follow_links).st_mode
        except OSError:
            mode = stat.S_IFREG
        if not stat.S_ISREG(mode):
            raise DataFileError(f"{Path(path).name} is {_kind(mode)}: refused") from None
        raise DataFileError(f"{Path(path).name}: cannot open ({err.strerror})") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise DataFileError(f"{Path(path).name} is {_kind(info.st_mode)}: refused")
        if info.st_size > max_bytes:
            raise DataFileError(
                f"{Path(path).name} is {info.st_size} bytes, more than the {max_bytes} allowed"
            )
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > max_bytes:
                raise DataFileError(f"{Path(path).name} grew past {max_bytes} bytes while read")
        return b"".join(chunks)
    except OSError as err:
        raise DataFileError(f"{Path(path).name}: cannot read ({err.strerror})") from None
    finally:
        os.close(fd)


def check_name(name: str, suffix: str) -> str:
    """The file name for a name typed into a field: checked, with ``suffix`` added.

    Args:
        name: What the user typed (``"board"`` or ``"board.toml"``).
        suffix: The file type, with its dot (``".toml"``).

    Raises:
        DataFileError: If it is not a plain file name.
    """
    if not isinstance(name, str):
        raise DataFileError(f"a file name must be text, got {type(name).__name__}")
    name = name.strip()
    if not name:
        raise DataFileError("give a file name")
    shown = name if len(name) <= 40 else name[:40] + "…"
    if "/" in name or "\\" in name:
        raise DataFileError(f"{shown!r}: give a name, not a path (files live in the data folder)")
    if ".." in name:
        raise DataFileError(f"{shown!r}: '..' is not allowed in a name")
    if not name.endswith(suffix):
        if Path(name).suffix and Path(name).suffix.lower() in (".toml", ".npz", ".json", ".csv"):
            raise DataFileError(f"{shown!r}: this field takes {suffix} files")
        name += suffix
    if len(name) > MAX_NAME_CHARS or not _NAME.fullmatch(name):
        raise DataFileError(
            f"{shown!r}: a name has at most {MAX_NAME_CHARS} characters: letters, digits, "
            "space, '_', '-', '+', '.' (not first)"
        )
    return name


class DataFolder:
    """The folder the studio keeps its presets and runs in (created on first use).

    Args:
        root: The folder (relative to the working directory, or absolute).
    """

    def __init__(self, root: str | Path = DEFAULT_DATA_DIR):
        self._given = Path(root).expanduser()

    def problem(self) -> str:
        """Why the folder could never be used ("" when it can be, or be created).

        Checked at start-up, so a studio told to keep its files in ``/dev/null``
        or under a read-only folder says so then, not at the first save.
        """
        path = self.location
        if path.exists() or path.is_symlink():
            if not path.is_dir():
                return f"{path} exists and is not a folder"
            return "" if os.access(path, os.W_OK | os.X_OK) else f"{path} is not writable"
        parent = path.parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            return f"{parent} is not a folder, so {path} cannot be created"
        if not os.access(parent, os.W_OK | os.X_OK):
            return f"{parent} is not writable, so {path} cannot be created"
        return ""

    @property
    def location(self) -> Path:
        """Where the folder is (or will be, once something is saved), without creating it."""
        return self._given.absolute()

    @property
    def root(self) -> Path:
        """The folder, resolved (created when missing)."""
        try:
            self._given.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise DataFileError(f"cannot create the data folder {self._given}: {err}") from None
        root = self._given.resolve()
        if not root.is_dir():
            raise DataFileError(f"the data folder {root} is not a folder")
        return root

    def _target(self, name: str, suffix: str) -> tuple[Path, Path]:
        """(the path inside the folder, the real file it stands for)."""
        root = self.root
        target = root / check_name(name, suffix)
        real = Path(os.path.realpath(target))
        if real.parent != root:
            raise DataFileError(f"{target.name} links out of the data folder: refused")
        return target, real

    def read_bytes(self, name: str, suffix: str, max_bytes: int) -> bytes:
        """Read a file of the folder (a regular file of at most ``max_bytes`` bytes).

        Raises:
            DataFileError: On a bad name, a link out, a special file or a file too large.
        """
        _, real = self._target(name, suffix)
        return read_regular_file(real, max_bytes, follow_links=False)

    def write_bytes(self, name: str, suffix: str, data: bytes) -> Path:
        """Write (create or replace) a file of the folder, atomically.

        Returns:
            The file written.

        Raises:
            DataFileError: On a bad name, a link out or a special file in the way, or
                when the folder is not writable.
        """
        target, real = self._target(name, suffix)
        try:
            info = os.lstat(real)
        except FileNotFoundError:
            info = None
        if info is not None and not stat.S_ISREG(info.st_mode):
            raise DataFileError(f"{target.name} is {_kind(info.st_mode)}: not overwritten")
        try:
            fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".part-", suffix=suffix)
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                os.chmod(tmp, 0o644)
                os.replace(tmp, target)  # replaces a link in the folder, never follows it
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as err:
            raise DataFileError(f"cannot write {target.name}: {err.strerror or err}") from None
        return target

    def names(self, suffix: str) -> list[str]:
        """Regular files of the folder with this suffix, newest first (symlinks out left out).

        Listing does not create the folder: the first save does.
        """
        if not self._given.is_dir():
            return []
        root = self.root
        found = []
        try:
            with os.scandir(root) as entries:
                for entry in entries:
                    if not entry.name.endswith(suffix) or entry.name.startswith("."):
                        continue
                    try:
                        check_name(entry.name, suffix)
                        _, real = self._target(entry.name, suffix)
                        info = os.stat(real)
                    except (DataFileError, OSError):
                        continue
                    if stat.S_ISREG(info.st_mode):
                        found.append((info.st_mtime, entry.name))
        except OSError:
            return []
        found.sort(key=lambda item: (-item[0], item[1]))
        return [name for _, name in found[:MAX_LISTED]]
