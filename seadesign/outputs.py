"""Writing output files atomically: a failure never leaves a half-written file behind.

Each file is written to a temporary file in the destination directory, flushed to disk and then
renamed over the destination (``os.replace`` is atomic on POSIX). Files the user already has in
the directory are left alone; a set of files is committed in the order given, so the file that
marks a complete result (``design.json``) can go last.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

from seadesign.errors import OutputError, Problem, SpecError


def prepare_directory(directory: Path) -> None:
    """Create ``directory`` (and parents); refuse a path that is a file (exit code 2)."""
    check_destination(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SpecError(
            [Problem("", f"cannot create output directory: {err.strerror}")], str(directory)
        ) from err


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _stage(path: Path, data: bytes) -> str:
    """Write ``data`` to a temporary file next to ``path``, flushed to disk; returns its name."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OutputError(str(path), err.strerror or str(err)) from err
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        # The permissions a plain open(path, "w") would give, not mkstemp's 0600.
        os.chmod(tmp, 0o666 & ~_umask())
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise OutputError(str(path), err.strerror or str(err)) from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def check_destination(directory: Path) -> None:
    """Refuse, before any work, an output directory that could not be created or written.

    Creates nothing: the nearest existing ancestor must be a writable directory.
    """
    if directory.exists() and not directory.is_dir():
        raise SpecError([Problem("", "output path exists and is not a directory")], str(directory))
    probe = directory
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise SpecError([Problem("", f"{probe} is not a directory")], str(directory))
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(str(directory), f"{probe} is not writable")


def write_files(directory: Path, files: Mapping[str, bytes]) -> list[Path]:
    """Write every file atomically; either all are replaced or (on a write error) none is.

    All files are first staged as flushed temporary files in ``directory``; only when every one
    is complete are they renamed into place, in the given order (so ``design.json`` can go
    last). A failure while staging removes the staged files and leaves the directory as it was.
    """
    prepare_directory(directory)
    staged: list[tuple[str, Path]] = []
    try:
        for name, data in files.items():
            path = directory / name
            staged.append((_stage(path, data), path))
        out = []
        for tmp, path in staged:
            try:
                os.replace(tmp, path)
            except OSError as err:
                raise OutputError(str(path), err.strerror or str(err)) from err
            out.append(path)
        return out
    finally:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
