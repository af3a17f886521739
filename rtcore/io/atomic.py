"""Atomic file writes: a temporary file in the same directory, fsync, rename.

A reader (or a crash at any moment: SIGINT, SIGTERM, SIGKILL, a full disk)
sees either the previous file or the complete new one, never a partial one:
the data goes to ``.NAME.XXXXXX.tmp.EXT`` beside the target, is flushed to disk
with ``fsync``, and only then replaces the target with :func:`os.replace`
(atomic on POSIX and Windows within one file system). On any failure,
including ``KeyboardInterrupt``, the temporary file is removed and the target
is left untouched. Only a SIGKILL can leave a stray ``.tmp`` file behind,
never a damaged target.

The new file keeps the permissions of the one it replaces. It is a new file
(a new inode): a hard link to the previous one keeps the previous contents.
Rewriting in place would keep the link but cannot be atomic, so rtcore never
does it.

A full disk does not always raise where the data is written (libpng, under
OpenImageIO, ignores short writes), so nothing is installed on trust: every
writer checks what reached the file before the rename. :func:`atomic_open`
compares the file's size with the bytes written; :func:`atomic_path` takes a
``verify`` callable (the image writers re-read the file they wrote). A file
that fails its check raises :class:`ShortWriteError` and the target is kept.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Callable, Iterator


class ShortWriteError(OSError):
    """What reached the disk is not what was written (a full disk, a lost write):
    nothing was installed. One line naming the target."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_path(path: str | os.PathLike) -> None:
    """Flush a written file's data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(directory: Path) -> None:
    # The rename itself is durable only once the directory is flushed (POSIX only)
    with contextlib.suppress(OSError, AttributeError):
        fd = os.open(directory, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _mode_for(target: Path) -> int:
    """The permissions of the new file: those of the file it replaces (a private 0600 render
    stays private), else what a plain ``open()`` gives (mkstemp's file is private)."""
    try:
        return target.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


def _name_the_target(exc: BaseException, tmp: Path, target: Path) -> None:
    """Make ``exc`` name the output the user gave, not the hidden temporary file."""
    if isinstance(exc, OSError) and exc.filename is not None and str(exc.filename) == str(tmp):
        exc.filename = str(target)
    elif exc.args and isinstance(exc.args[0], str) and tmp.name in exc.args[0]:
        exc.args = (exc.args[0].replace(str(tmp), str(target)).replace(tmp.name, target.name), *exc.args[1:])


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, verify: Callable[[Path], None] | None = None) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``.

    The temporary name keeps the target's extension, so libraries that choose
    the format by extension (OpenImageIO) write the right one.

    Parameters
    ----------
    path : path-like
        The target.
    verify : callable, optional
        ``verify(tmp)`` after the data is flushed and before the rename; it
        raises (an ``OSError``, best :class:`ShortWriteError`) if the file is
        not whole. An empty file is always refused.

    Examples
    --------
    >>> with atomic_path("out.exr") as tmp:   # doctest: +SKIP
    ...     write_something(tmp)
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise FileNotFoundError(f"{target}: directory {directory} does not exist")
    fd, name = tempfile.mkstemp(dir=directory, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        fsync_path(tmp)
        if tmp.stat().st_size == 0:
            raise ShortWriteError(f"{target}: nothing was written (disk full?); the previous file is kept")
        if verify is not None:
            verify(tmp)
        os.chmod(tmp, _mode_for(target))
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        _name_the_target(exc, tmp, target)
        raise
    _fsync_dir(directory)


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", *, verify: Callable[[Path], None] | None = None,
                **kwargs):
    """Open a temporary file for writing; on success it replaces ``path``.

    ``mode`` is ``"wb"`` or ``"w"`` (with ``encoding`` etc. in ``kwargs``);
    ``verify`` as :func:`atomic_path`'s, after the size check.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open: mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path, verify) as tmp:
        with open(tmp, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
            # Every byte written must be in the file
            written = (f.buffer if hasattr(f, "buffer") else f).tell()
            on_disk = os.fstat(f.fileno()).st_size
            if on_disk != written:
                raise ShortWriteError(f"{path}: only {on_disk} of {written} bytes reached the disk (disk full?); "
                                      "the previous file is kept")
