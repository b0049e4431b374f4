"""``package://`` URIs, the ROS convention for files of a robot description package, resolved
in one function, ``resolve_uri``.

``package://PKG/REST`` names the file ``REST`` of the package ``PKG``. It is searched, in order,
in the roots ``search_roots`` lists: the spec's ``robot.package_dirs`` (relative to the spec
file), then the installed share folders, ``cmeel.prefix/share`` in every ``sys.path`` entry (where
the wheels of ``example-robot-data``, the extra ``seadesign[robots]``, put their files) and
``share`` under ``sys.prefix``. In a root ``D`` the file is ``D/PKG/REST``, or ``D/REST`` when
``D`` is itself the package's folder (its name is ``PKG``). A plain path (no scheme) is relative
to the spec file's folder; ``file://`` is an absolute path.
"""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "package://"
FILE = "file://"

#: What installs the public robot descriptions (said when a ``package://`` URI is not found).
ROBOTS_EXTRA = "pip install seadesign[robots] provides example-robot-data"


def installed_share_dirs() -> list[Path]:
    """The installed share folders: ``cmeel.prefix/share`` in every ``sys.path`` entry, then
    ``sys.prefix/share`` (those that exist)."""
    out: list[Path] = []
    for entry in sys.path:
        d = Path(entry or ".") / "cmeel.prefix" / "share"
        if d.is_dir() and d not in out:
            out.append(d)
    d = Path(sys.prefix) / "share"
    if d.is_dir() and d not in out:
        out.append(d)
    return out


def search_roots(package_dirs: list[str] | tuple[str, ...], base_dir: Path) -> list[Path]:
    """The roots a ``package://`` URI is searched in, in order (module docstring)."""
    return [base_dir / d for d in package_dirs] + installed_share_dirs()


def resolve_uri(uri: str, roots: list[Path], base_dir: Path) -> Path | None:
    """The file ``uri`` names (module docstring), or None if no root holds it."""
    if uri.startswith(FILE):
        path = Path(uri[len(FILE) :])
        return path if path.is_file() else None
    if not uri.startswith(PACKAGE):
        path = base_dir / uri
        return path if path.is_file() else None
    package, _, rest = uri[len(PACKAGE) :].partition("/")
    for root in roots:
        for candidate in (root / package / rest, root / rest if root.name == package else None):
            if candidate is not None and candidate.is_file():
                return candidate
    return None


def describe_search(uri: str, roots: list[Path]) -> str:
    """Where ``uri`` was searched, for a message."""
    package = uri[len(PACKAGE) :].partition("/")[0]
    where = ", ".join(str(r) for r in roots) or "no folder (no robot.package_dirs, no share)"
    return (
        f"package {package!r} not found in robot.package_dirs nor the installed share folders "
        f"(searched: {where}); {ROBOTS_EXTRA}"
    )
