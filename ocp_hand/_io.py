"""File helpers: atomic writes and safe text reads, with one-line errors for every OS failure."""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .errors import InputError


def json_ready(value: Any) -> Any:
    """``value`` with numpy arrays and scalars as lists and numbers, and every number that is
    not finite (NaN, infinity) as None: what strict JSON can hold."""
    if isinstance(value, dict):
        return {k: json_ready(x) for k, x in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(x) for x in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def json_text(doc: Any, indent: int | None = 1) -> str:
    """``doc`` as strict JSON text (:func:`json_ready`: no bare NaN), with a final newline."""
    return json.dumps(json_ready(doc), indent=indent, allow_nan=False) + "\n"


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


_KINDS = (
    (stat.S_ISDIR, "is a directory"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISFIFO, "is a FIFO (named pipe), not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


def output_target(path: str | os.PathLike[str]) -> Path:
    """The file a write to ``path`` replaces, checked before any work.

    A symlink is followed to the file it names (the write goes through it and the link
    stays); what is there must be a regular file or nothing, and its directory must exist.

    Raises
    ------
    InputError
        One line naming ``path``: a directory, a device, a FIFO or a socket, or a missing
        directory.
    """
    given = Path(path)
    target = Path(os.path.realpath(given)) if given.is_symlink() else given
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise os_error(given, "cannot write", exc) from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        reason = next((r for test, r in _KINDS if test(st.st_mode)), "is not a regular file")
        raise InputError(f"{given}: cannot write: {reason}")
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.exists():
        raise InputError(f"{given}: cannot write: directory {directory} does not exist")
    if not directory.is_dir():
        raise InputError(f"{given}: cannot write: {directory} is not a directory")
    return target


class AtomicFile:
    """A file written beside its target under a temporary name and renamed over it at the
    end (:func:`output_target` checks the target first).

    A reader never sees a half-written file, and an existing file stays as it was if
    anything fails before the rename (a full disk included); a symlink is written
    through. Every OS failure names the target, not the temporary file. With ``durable``
    (default) the file is on disk (fsync) before the rename, so that not even a power cut
    leaves an empty file under the name; without it, a caller that writes many files
    checks them another way (``ocp-hand batch`` keeps each output's hash in its record,
    and syncs once at the end). An existing file's permission bits are kept.

    Examples
    --------
    >>> with AtomicFile("out.gif") as tmp:          # doctest: +SKIP
    ...     animation.save(tmp)
    """

    def __init__(self, path: str | os.PathLike[str], durable: bool = True):
        self.given = Path(path)
        self.target = output_target(path)
        self.durable = durable
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        directory = self.target.parent if str(self.target.parent) else Path(".")
        try:
            fd, tmp = tempfile.mkstemp(
                prefix=f".{self.target.name}.",
                suffix=TEMP_SUFFIX + self.target.suffix,
                dir=directory,
            )
            os.close(fd)
        except OSError as exc:
            raise os_error(self.given, "cannot write", exc) from None
        self.tmp = Path(tmp)
        return self.tmp

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        assert self.tmp is not None
        if _discarded(self.tmp, self.given, exc):
            return
        try:
            if self.durable:
                fd = os.open(self.tmp, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            try:
                mode = stat.S_IMODE(os.stat(self.target).st_mode)
            except FileNotFoundError:
                mode = 0o666 & ~_umask()  # mkstemp makes 0600; give the usual file mode
            os.chmod(self.tmp, mode)
            os.replace(self.tmp, self.target)
        except OSError as exc:
            _remove_quietly(self.tmp)
            raise os_error(self.given, "cannot write", exc) from None


TEMP_SUFFIX = ".tmp"
"""Marks the temporary files :class:`AtomicFile` writes: ``.<name>.<random>.tmp<suffix>``
(the target's own suffix last, for writers that choose the format by it)."""


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, durable: bool = True) -> None:
    """Write ``data`` to ``path`` through :class:`AtomicFile` (see there).

    Raises
    ------
    InputError
        One line naming the path and the OS's reason (not a regular file, missing
        directory, permission, read-only file system, disk full).
    """
    with AtomicFile(path, durable) as tmp, open(tmp, "wb") as fh:
        _write_all(fh, data)


def _write_all(fh: BinaryIO, data: bytes) -> None:
    """Write ``data`` and hand it to the OS (where a full disk shows)."""
    fh.write(data)
    fh.flush()


def atomic_write_text(path: str | os.PathLike[str], text: str, durable: bool = True) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` through :class:`AtomicFile`.

    Raises
    ------
    InputError
        As :func:`atomic_write_bytes`.
    """
    atomic_write_bytes(path, text.encode("utf-8"), durable)


def _discarded(tmp: Path, given: Path, exc: object) -> bool:
    """After a failure inside a ``with`` block (``exc`` not None): the temporary ``tmp``
    removed, an OS failure raised again naming ``given``; whether there was a failure."""
    if exc is None:
        return False
    _remove_quietly(tmp)
    if isinstance(exc, OSError):
        raise os_error(given, "cannot write", exc) from None
    return True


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

    An interrupted or failed write leaves an existing directory as it was; a symlink to a
    directory is written through; while one process writes the directory, another is
    refused (:class:`OutputLock`).

    Parameters
    ----------
    target : path-like
        The directory to (re)place.
    what : str
        What writes it, for the message a second writer gets.
    lock : bool
        Take the lock here (False: the caller holds an :class:`OutputLock` on ``target``
        for longer, from before its work starts).

    Examples
    --------
    >>> with AtomicDirectory("out") as tmp:        # doctest: +SKIP
    ...     (tmp / "report.md").write_text("...")
    """

    def __init__(
        self, target: str | os.PathLike[str], what: str = "ocp-hand process", lock: bool = True
    ):
        self.given = Path(target)
        self.target = Path(os.path.realpath(self.given)) if self.given.is_symlink() else self.given
        self.tmp: Path | None = None
        self._lock = OutputLock(self.target, what) if lock else None

    def __enter__(self) -> Path:
        parent = self.target.parent if str(self.target.parent) else Path(".")
        if self.target.exists() and not self.target.is_dir():
            raise InputError(f"{self.given}: cannot write: exists and is not a directory")
        if not parent.is_dir():
            raise InputError(f"{self.given}: cannot write: directory {parent} does not exist")
        if self._lock is not None:
            self._lock.__enter__()
        try:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        except OSError as exc:
            if self._lock is not None:
                self._lock.__exit__()
            raise os_error(self.given, "cannot write", exc) from None
        return self.tmp

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        try:
            self._swap(exc)
        finally:
            if self._lock is not None:
                self._lock.__exit__()

    def _swap(self, exc: object) -> None:
        assert self.tmp is not None
        if _discarded(self.tmp, self.given, exc):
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
            raise os_error(self.given, "cannot write", exc) from None
        if old is not None:
            _remove_quietly(old)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class OutputLock:
    """An exclusive lock on an output (a file or a directory) while one process writes it:
    a second writer is refused at once, with the holder's pid, instead of mixing its
    output with the first's or losing one of the two.

    The lock is ``fcntl.flock`` on a sibling file ``.<name>.lock`` (removed when
    released; a lock left by a killed process is free again, since the kernel drops it
    with the process).

    Parameters
    ----------
    target : path-like
        The output.
    what : str
        What holds it, for the message (``"ocp-hand report"``).

    Raises
    ------
    InputError
        On entry, when another process holds the lock.
    """

    def __init__(self, target: str | os.PathLike[str], what: str = "ocp-hand"):
        self.target = Path(target)
        parent = self.target.parent if str(self.target.parent) else Path(".")
        self.path = parent / f".{self.target.name}.lock"
        self.what = what
        self._fd: int | None = None

    def __enter__(self) -> OutputLock:
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise os_error(self.target, "cannot lock", exc) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise InputError(
                    f"{self.target}: another {self.what} is writing it (pid {holder}); "
                    "wait for it to end or choose another output"
                ) from None
            try:  # the file may have been removed by its last holder in between
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self._fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self._fd)  # releases the lock
        self._fd = None
