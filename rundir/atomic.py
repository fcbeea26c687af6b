"""Atomic file output: the one writer of every file the project rewrites.

A file is written to a temporary name in its own directory, flushed to disk
and renamed over the target, so that a reader (or a run killed midway) sees
either the old file or the new one, never half of either. A full disk or a
read-only directory raises :class:`OSError` before the target is touched.
"""
import json
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text", "atomic_write_json",
           "create_new", "set_default_mode"]


def set_default_mode(path):
    """Give ``path`` the mode a newly created file gets (0666 minus the
    umask); :func:`tempfile.mkstemp` creates files readable by the owner only."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


def create_new(path):
    """A binary file newly created at ``path`` for writing: never through a
    link, never over a file that is there (FileExistsError)."""
    return os.fdopen(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644), "wb")


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` through a temporary file in the same
    directory, ``fsync`` and :func:`os.replace`. The :class:`OSError` of a
    full disk or a read-only directory names ``path`` (a failed ``write``
    names no file)."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise _naming(exc, path) from exc
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        set_default_mode(tmp)
        os.replace(tmp, path)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _naming(exc, path) from exc
        raise


def _naming(exc, path):
    """The error of writing ``path``, named after it (not the temporary file)."""
    if exc.errno is None:
        return exc
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def atomic_write_text(path, text: str):
    """Text version of :func:`atomic_write_bytes` (UTF-8, ``\\n`` line ends)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path, obj):
    """``obj`` as indented JSON (no NaN: JSON has none)."""
    atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")
