"""The files of an archive on disk: paths, checks before a run, the lock, atomic replacement.

An archive ``run.h5`` has two companions, ``run.h5.journal`` (the changes since the last
snapshot, :mod:`contband.io.journal`) and ``run.h5.lock`` (held by the one writer).
Everything here is checked *before* a run computes anything (:func:`check_output`,
:func:`check_archive`, :func:`check_space`):

* a symbolic link is followed deliberately: the archive, its journal and its lock are
  those of the link's target (:func:`target`), so the link stays a link and a second
  writer through another spelling of the path (the link, the target, ``./``) is refused
  by the same lock; a link loop is refused;
* a file that is not a regular file (a FIFO, a device) is refused (reading a FIFO would
  block for ever);
* a read-only archive (no write permission bit) is never replaced, not even by root:
  ``chmod u+w`` it or write another file;
* the directory must be writable, and the file system must have room for a snapshot, its
  temporary copy and the journal (:data:`MIN_FREE` plus twice what is there already);
  a larger estimate that does not fit is a warning.

:func:`replace_atomically` writes a whole file through a temporary file in the same
directory (mode of the file it replaces kept), ``fsync`` and ``os.replace``: a failure
(full disk, permission) leaves the previous file as it was and removes the temporary.
"""

from __future__ import annotations

import errno
import fcntl
import os
import stat
import uuid
import warnings
from pathlib import Path

from contband._core.errors import (
    ArchiveError,
    ArchiveLockedError,
    ArchiveWriteError,
    ContbandWarning,
    PathError,
)
from contband._core.resources import format_bytes

EXTENSIONS = (".h5", ".hdf5")
#: Free bytes a run needs besides twice the archive and journal already there: the first
#: snapshot, its temporary copy, the lock and the first journal records.
MIN_FREE = 64 * 1024


def as_path(path, what: str = "path") -> Path:
    """``path`` as a :class:`~pathlib.Path`; a one-line error for anything else or ``""``."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    try:
        text = os.fspath(path)
    except TypeError:
        from contband._core.checks import show

        raise PathError(f"{what} must be a file name (str or os.PathLike), got "
                        f"{type(path).__name__} {show(path, 40)}") from None
    if not text.strip():
        raise PathError(f"{what} must not be empty")
    if "\0" in text:
        raise PathError(f"{what} must not contain a NUL character, got {text!r:.60}")
    return Path(text)


def check_archive(path, what: str = "") -> Path:
    """An existing archive to read or continue: a regular file (links followed).

    Raises
    ------
    ArchiveError
        No such file, a directory, FIFO or device, a link that cannot be followed.
    PathError
        Not a path (a number, ``""``).
    """
    p = as_path(path, what or "archive")
    try:
        t = target(p)
    except PathError as exc:
        raise ArchiveError(str(exc)) from None
    try:
        st = os.stat(t)
    except FileNotFoundError:
        raise ArchiveError(f"{p}: no such file" + (f" (the link points to {t})"
                                                   if t != p else "")) from None
    except OSError as exc:
        raise ArchiveError(f"{p} cannot be read: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ArchiveError(f"{p} is a directory, not an archive")
    if not stat.S_ISREG(st.st_mode):
        raise ArchiveError(f"{p} is not a regular file (a FIFO, socket or device)")
    return t


def target(path) -> Path:
    """The file an archive path names: a symbolic link's target (followed deliberately).

    Raises
    ------
    PathError
        A link loop, or a chain of links too long to follow.
    """
    p = as_path(path)
    if not p.is_symlink():
        return p
    try:
        return Path(os.path.realpath(p, strict=True))
    except FileNotFoundError:  # a dangling link: the target will be created
        return Path(os.path.realpath(p))
    except OSError as exc:
        raise PathError(f"{p} is a symbolic link that cannot be followed "
                        f"({exc.strerror or exc}); give the file itself") from None


def journal_path(path) -> Path:
    """The journal beside ``path`` (``run.h5`` -> ``run.h5.journal``), links followed."""
    return Path(os.fspath(target(path)) + ".journal")


def lock_path(path) -> Path:
    """The lock file beside ``path``, links followed."""
    return Path(os.fspath(target(path)) + ".lock")


def _mode(st: os.stat_result) -> str:
    return f"{stat.S_IMODE(st.st_mode):04o}"


def check_file(path, option: str = "") -> os.stat_result | None:
    """``stat`` of an existing archive path (None if absent); refuse what is not a file."""
    p = as_path(path)
    what = f"{option} {p}" if option else str(p)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise PathError(f"{what} cannot be used: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise PathError(f"{what} is a directory; give a file name ending in .h5")
    if not stat.S_ISREG(st.st_mode):
        raise PathError(f"{what} is not a regular file (a FIFO, socket or device); give a "
                        f"file name ending in .h5")
    return st


def check_writable(path, option: str = "") -> None:
    """Refuse to replace a read-only file, or to write into an unwritable directory."""
    p = target(path)
    shown = f"{option} {path}" if option else os.fspath(path)
    st = check_file(p, option)
    if st is not None and not st.st_mode & 0o222:
        raise PathError(f"{shown} is read-only (mode {_mode(st)}): contband does not replace "
                        f"it; make it writable (chmod u+w {path}) or write another file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise PathError(f"{shown}: the directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise PathError(f"{shown}: the directory {parent} is not writable")


def free_bytes(path) -> float:
    """Bytes an unprivileged process may still write where ``path`` is (or will be) made.

    The nearest existing directory counts (a folder still to be created lies on its
    file system).
    """
    parent = target(path).parent
    while str(parent) not in ("", ".") and not parent.exists() and parent != parent.parent:
        parent = parent.parent
    try:
        st = os.statvfs(parent if str(parent) else ".")
    except OSError:  # pragma: no cover - unknown: do not refuse
        return float("inf")
    return float(st.f_bavail) * st.f_frsize


def _size(p: Path) -> int:
    try:
        return os.stat(p).st_size
    except OSError:
        return 0


def check_space(path, estimate: float = 0.0, what: str = "the run", option: str = "") -> None:
    """Refuse a run whose archive cannot even start; warn when ``estimate`` may not fit.

    The minimum is :data:`MIN_FREE` plus twice the archive and journal already there (a
    resume writes the whole file again through a temporary copy). ``estimate`` is the
    most the run may write (e.g. every point of every branch), for the warning.
    """
    p = target(path)
    have = _size(p) + _size(journal_path(p))
    need = MIN_FREE + 2 * have
    free = free_bytes(p)
    shown = f"{option} {path}" if option else os.fspath(path)
    if free < need:
        raise ArchiveWriteError(
            f"{shown}: only {format_bytes(free)} free on its file system; writing the "
            f"archive needs at least {format_bytes(need)} (free some space or write "
            f"elsewhere)")
    if estimate > free:
        warnings.warn(f"{shown}: {format_bytes(free)} free; {what} may write up to "
                      f"{format_bytes(estimate)}: if the disk fills, the run stops and "
                      f"keeps every point written so far", ContbandWarning, stacklevel=2)


def check_output(path, force: bool = False, *, option: str = "--out") -> Path:
    """Check that ``path`` can receive a new archive; raise one line if not.

    Returns the path to write (a symbolic link's target).

    Raises
    ------
    PathError
        Wrong extension (``.h5``/``.hdf5``), a directory or other non-file, a read-only
        file, a missing or unwritable directory, a link loop.
    ArchiveError
        An existing file that is not a contband archive (unless ``force``).
    ArchiveLockedError
        Another process is writing it.
    ArchiveWriteError
        No room for the archive on its file system.
    """
    from contband.io import hdf5

    given = as_path(path, option or "path")
    if given.suffix.lower() not in EXTENSIONS:
        raise PathError(f"{option} {given}: the archive must end in .h5 or .hdf5")
    p = target(given)
    check_writable(given, option)
    if p.exists() and not force and not hdf5.is_archive(p):
        raise ArchiveError(f"{option} {given} exists and is not a contband archive; use "
                           f"--force to overwrite it")
    holder = lock_holder(p)
    if holder is not None:
        raise ArchiveLockedError(f"{given} is being written by another process ({holder}); "
                                 f"wait for it to finish or write another file")
    check_space(given, option=option)
    return p


def lock_holder(path) -> str | None:
    """Who holds the write lock of ``path`` (``'pid N'``), or None when nobody does."""
    try:
        fd = os.open(lock_path(path), os.O_RDONLY)
    except (OSError, PathError):
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except OSError:
        try:
            text = os.pread(fd, 64, 0).decode(errors="replace").strip()
        except OSError:
            text = ""
        return f"pid {text}" if text else "another process"
    finally:
        os.close(fd)
    return None


class Lock:
    """Exclusive ``flock`` on ``path.lock`` (released by the OS if the process dies)."""

    def __init__(self, path) -> None:
        self.path = lock_path(path)
        self.fd = -1
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise PathError(f"cannot create the lock file {self.path}: "
                                f"{exc.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip()
                os.close(fd)
                raise ArchiveLockedError(
                    f"{os.fspath(path)} is being written by another process"
                    f"{' (pid ' + holder + ')' if holder else ''}; wait for it to finish "
                    f"or write another file") from None
            # the file may have been unlinked by the previous holder meanwhile: retry
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        self.fd = fd
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, str(os.getpid()).encode(), 0)
        except OSError as exc:  # a full disk: the lock holds without the pid in it
            if exc.errno != errno.ENOSPC:
                self.release()
                raise write_error(self.path, exc, "nothing was written") from None

    def release(self) -> None:
        """Remove the lock file and release the lock."""
        if self.fd < 0:
            return
        try:
            os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = -1


def write_error(path, exc: OSError, on_disk: str) -> ArchiveWriteError:
    """One line: what could not be written, why, and what is on disk now (``on_disk``)."""
    why = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        why = "no space left on the device"
    elif exc.errno == errno.EDQUOT:
        why = "disk quota exceeded"
    return ArchiveWriteError(f"cannot write {os.fspath(path)}: {why}; {on_disk}")


def replace_atomically(path, data: bytes, on_disk: str | None = None) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``.

    ``on_disk`` is what the error says is on disk after a failure (default: the previous
    file is unchanged, which is what a failed replacement leaves).
    """
    p = target(path)
    tmp = p.parent / f".{p.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    try:
        mode = stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mode = 0o644
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.fchmod(fd, mode)
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, p)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        default = (f"the previous {p.name} is unchanged" if p.exists()
                   else f"no {p.name} was written")
        raise write_error(p, exc, on_disk or default) from None
    try:  # make the rename durable too
        dfd = os.open(p.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def clean_temporaries(path) -> None:
    """Remove the temporary files a killed writer of ``path`` left behind."""
    p = target(path)
    for tmp in p.parent.glob(f".{p.name}.tmp-*"):
        try:
            tmp.unlink()
        except OSError:
            pass


def drop_journal(path) -> None:
    """Delete the journal of ``path`` (the snapshot now holds everything)."""
    try:
        journal_path(path).unlink()
    except OSError:
        pass


__all__ = ["EXTENSIONS", "MIN_FREE", "Lock", "as_path", "check_archive", "check_file",
           "check_output", "check_space", "check_writable", "clean_temporaries",
           "drop_journal", "free_bytes", "journal_path", "lock_holder", "lock_path",
           "replace_atomically", "target", "write_error"]
