"""Small file helpers: atomic writes and safe text reads."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from .errors import InputError


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    A reader never sees a half-written file, and an existing file is left as
    it was if anything fails before the rename.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise InputError(f"{target}: directory {directory} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_text(path: str | os.PathLike[str], what: str = "file") -> str:
    """Read a UTF-8 text file, with one-line errors for the usual failures.

    Parameters
    ----------
    path : path-like
        File to read.
    what : str
        What the file is, for the message (e.g. ``"key-frame file"``).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: {what} does not exist")
    if p.is_dir():
        raise InputError(f"{p}: {what} is a directory, not a file")
    data = p.read_bytes()
    if not data.strip():
        raise InputError(f"{p}: {what} is empty")
    if b"\x00" in data:
        raise InputError(f"{p}: {what} is binary, not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: {what} is not UTF-8 text (byte {exc.start})") from None
