"""File helpers: atomic writes and safe text reads, with one-line errors for every OS failure."""

from __future__ import annotations

import errno
import os
import shutil
import tempfile
from pathlib import Path

from .errors import InputError


def os_error(path: str | os.PathLike[str], action: str, exc: OSError) -> InputError:
    """A one-line :class:`InputError` for an OS failure on ``path``.

    Parameters
    ----------
    path : path-like
        The file or directory concerned.
    action : str
        What was being done (``"cannot write"``, ``"cannot read"``).
    exc : OSError
        The failure.
    """
    reasons = {
        errno.ENOENT: "no such file or directory",
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.EROFS: "read-only file system",
        errno.ENOSPC: "no space left on device",
        errno.EDQUOT: "disk quota exceeded",
        errno.ENOTDIR: "a part of the path is not a directory",
        errno.EISDIR: "is a directory",
        errno.ENAMETOOLONG: "file name too long",
    }
    reason = reasons.get(exc.errno or -1) or exc.strerror or type(exc).__name__
    return InputError(f"{path}: {action}: {reason}")


def _write_all(fh: object, text: str, durable: bool = True) -> None:
    fh.write(text)  # type: ignore[attr-defined]
    fh.flush()  # type: ignore[attr-defined]
    if durable:
        os.fsync(fh.fileno())  # type: ignore[attr-defined]


def atomic_write_text(path: str | os.PathLike[str], text: str, durable: bool = True) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename.

    A reader never sees a half-written file, and an existing file is left as
    it was if anything fails before the rename (full disk included). With
    ``durable`` (default) the file is on disk (fsync) before the rename, so that
    not even a power cut leaves an empty file under the name; without it, a
    caller that writes many files checks them another way (``ocp-hand batch``
    keeps each output's hash in its record, and syncs once at the end).

    Raises
    ------
    InputError
        One line naming the path and the OS's reason (missing directory, not a
        directory, permission, read-only file system, disk full).
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if target.is_dir():
        raise InputError(f"{target}: cannot write: is a directory")
    if not directory.exists():
        raise InputError(f"{target}: cannot write: directory {directory} does not exist")
    if not directory.is_dir():
        raise InputError(f"{target}: cannot write: {directory} is not a directory")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise os_error(target, "cannot write", exc) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            _write_all(fh, text, durable)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, target)
    except OSError as exc:
        _remove_quietly(tmp)
        raise os_error(target, "cannot write", exc) from None
    except BaseException:
        _remove_quietly(tmp)
        raise


def _remove_quietly(path: str | os.PathLike[str]) -> None:
    try:
        if os.path.isdir(path):
            shutil.rmtree(path, ignore_errors=True)
        elif os.path.lexists(path):
            os.unlink(path)
    except OSError:
        pass


def read_bytes(path: str | os.PathLike[str], what: str = "file") -> bytes:
    """Read a file's bytes, with one-line errors for the usual failures.

    Parameters
    ----------
    path : path-like
        File to read.
    what : str
        What the file is, for the message (e.g. ``"key-frame file"``).
    """
    p = Path(path)
    try:
        if p.is_dir():
            raise InputError(f"{p}: {what} is a directory, not a file")
        return p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: {what} does not exist") from None
    except OSError as exc:
        raise os_error(p, f"cannot read {what}", exc) from None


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
    data = read_bytes(p, what)
    if not data.strip():
        raise InputError(f"{p}: {what} is empty")
    if b"\x00" in data:
        raise InputError(f"{p}: {what} is binary, not text")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{p}: {what} is not UTF-8 text (byte {exc.start})") from None


class AtomicDirectory:
    """Write a directory's files into a temporary sibling, then swap it into place.

    An interrupted or failed write leaves an existing directory as it was.

    Parameters
    ----------
    target : path-like
        The directory to (re)place.

    Examples
    --------
    >>> with AtomicDirectory("out") as tmp:        # doctest: +SKIP
    ...     (tmp / "report.md").write_text("...")
    """

    def __init__(self, target: str | os.PathLike[str]):
        self.target = Path(target)
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        parent = self.target.parent if str(self.target.parent) else Path(".")
        if self.target.exists() and not self.target.is_dir():
            raise InputError(f"{self.target}: cannot write: exists and is not a directory")
        if not parent.is_dir():
            raise InputError(f"{self.target}: cannot write: directory {parent} does not exist")
        try:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        except OSError as exc:
            raise os_error(self.target, "cannot write", exc) from None
        return self.tmp

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            _remove_quietly(self.tmp)
            if isinstance(exc, OSError):
                raise os_error(self.target, "cannot write", exc) from None
            return
        old = None
        try:
            os.chmod(self.tmp, 0o777 & ~_umask())
            if self.target.exists():
                old = self.target.with_name(f".{self.target.name}.old-{os.getpid()}")
                os.replace(self.target, old)
            os.replace(self.tmp, self.target)
        except OSError as exc:
            if old is not None and not self.target.exists():
                os.replace(old, self.target)
            _remove_quietly(self.tmp)
            raise os_error(self.target, "cannot write", exc) from None
        if old is not None:
            _remove_quietly(old)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
