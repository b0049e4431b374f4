"""Shared fixtures: bundled specs and designs (designed once per session)."""

from __future__ import annotations

import os

# One OpenBLAS thread, as the commands run (seadesign.cli.common.single_threaded_blas): the
# matrices are small and the design and figure workers fill the cores. Read when numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# Under pytest-xdist the test processes already fill the cores: the commands' own worker pools
# (LMIs, figures, sweeps; seadesign.cores) get one process each, instead of forking more
# processes than cores. Tests that are about pools pass their worker count explicitly.
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("SEADESIGN_WORKERS", "1")

import copy
import warnings
from pathlib import Path
from typing import Any

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"


def spec_data(name: str) -> dict[str, Any]:
    """A bundled spec's YAML as data to edit, its ``robot.urdf`` made absolute so that the data
    validates (or is written) anywhere."""
    data: dict[str, Any] = yaml.safe_load((SPECS / f"{name}.yaml").read_text())
    robot = data.get("robot") or {}
    if "urdf" in robot:
        robot["urdf"] = str((SPECS / robot["urdf"]).resolve())
    return data


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The whole-pipeline tests (marked ``slow``, 10-45 s each) first, in their collected order,
    then the rest: pytest-xdist hands tests out in this order, so the long ones start while
    there are short ones left to fill the other cores, instead of one ending the run alone."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session")
def bench_data() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((SPECS / "bench_sea.yaml").read_text())
    return data


@pytest.fixture
def bench_dict(bench_data: dict[str, Any]) -> dict[str, Any]:
    return copy.deepcopy(bench_data)


def _design(name: str) -> Any:
    from seadesign.design.pipeline import design
    from seadesign.spec.spec import load_spec

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return design(load_spec(SPECS / name))


@pytest.fixture(scope="session")
def bench_design() -> Any:
    return _design("bench_sea.yaml")


@pytest.fixture(scope="session")
def mixed_design() -> Any:
    return _design("bench_force.yaml")
