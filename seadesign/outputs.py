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

from seadesign.errors import Problem, SpecError


def prepare_directory(directory: Path) -> None:
    """Create ``directory`` (and parents); refuse a path that is a file (exit code 2)."""
    if directory.exists() and not directory.is_dir():
        raise SpecError([Problem("", "output path exists and is not a directory")], str(directory))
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


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file + fsync + rename).

    The file gets the permissions a plain ``open(path, "w")`` would give (0666 less the umask),
    not the 0600 of the temporary file. An OSError becomes a SpecError naming the file (exit 2).
    """
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise SpecError([Problem("", f"cannot write: {err.strerror}")], str(path)) from err
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        raise SpecError([Problem("", f"cannot write: {err.strerror}")], str(path)) from err
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_files(directory: Path, files: Mapping[str, bytes]) -> list[Path]:
    """Write every file atomically, in the given order; returns the paths written."""
    prepare_directory(directory)
    out = []
    for name, data in files.items():
        path = directory / name
        write_atomic(path, data)
        out.append(path)
    return out
