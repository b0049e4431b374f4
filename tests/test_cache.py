"""The cache folder (``seadesign.cache``): where compiled plants, MuJoCo's log and internal-error
reports go, never the working directory."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from seadesign.cache import cache_dir, cache_root


def test_seadesign_cache_comes_first(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path / "mine"))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == tmp_path / "mine"
    assert cache_dir("plants") == tmp_path / "mine" / "plants"


def test_the_platforms_cache_folder_otherwise(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import platformdirs

    monkeypatch.delenv("SEADESIGN_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_root() == platformdirs.user_cache_path("seadesign", appauthor=False)
    if sys.platform.startswith("linux"):
        assert cache_root() == tmp_path / "xdg" / "seadesign"


def test_nothing_is_created_by_asking(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("SEADESIGN_CACHE", str(tmp_path / "c"))
    cache_dir("errors")
    assert not (tmp_path / "c").exists()
