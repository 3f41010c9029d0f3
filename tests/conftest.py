"""Fixtures the whole suite shares: the products built once, the plain C FMI host compiled once.

``build_dir`` is what ``boostsim build`` builds (every target of :data:`boostsim.build_all.TARGETS`:
the FMUs and the .ssp files), built ONCE per test session into a temporary folder, so every test
module tests the same built products. Tests read it; a test that edits a product copies it first.
Extracted FMUs (orchestrator/fmu_cache.py) go to a cache folder of the session, unless
``ORCHESTRATOR_FMU_CACHE`` is set: other checkouts' runs on the same machine share the default cache and
evict its least recently used entries, which could pull an FMU from under a run of this suite.
``ramp_fmus`` are the engine's small fixture FMUs (Source, Gain: ``tests/engine/fixtures``), also built
once, for the engine, hostile-input and OSP tests. Shared helpers that are not fixtures live in
``tests/support/``.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from support.chost import HOST_SRC, compile_host, compiler

RAMP_FIXTURES = Path(__file__).parent / "engine" / "fixtures"


@pytest.fixture(scope="session", autouse=True)
def session_fmu_cache(tmp_path_factory: pytest.TempPathFactory):
    """``ORCHESTRATOR_FMU_CACHE`` -> a folder of this session (inherited by the CLI subprocesses)."""
    from orchestrator.fmu_cache import CACHE_ENV

    if CACHE_ENV in os.environ:
        yield os.environ[CACHE_ENV]
        return
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp("fmu_cache"))
    try:
        yield os.environ[CACHE_ENV]
    finally:
        del os.environ[CACHE_ENV]


@pytest.fixture(scope="session")
def build_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Everything ``boostsim build`` builds, once for the session."""
    from boostsim import build_all

    out = tmp_path_factory.mktemp("build")
    build_all.build(out)
    return out


@pytest.fixture(scope="session")
def ssp(build_dir: Path) -> Path:
    """The nominal system as built."""
    return build_dir / "BoostAscent.ssp"


@pytest.fixture(scope="session")
def ramp_fmus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Source.fmu and Gain.fmu of the small Ramp system (``tests/engine/fixtures/ramp.ssd``), once."""
    from pythonfmu import FmuBuilder

    out = tmp_path_factory.mktemp("ramp_fmus")
    for name in ("Source", "Gain"):
        FmuBuilder.build_FMU(RAMP_FIXTURES / f"{name}.py", dest=out, project_files=[RAMP_FIXTURES / "unitslave.py"])
    return out


@pytest.fixture(scope="session")
def host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/support/hosts/host.c (a plain C FMI 2.0 host) compiled once; skipped without a C compiler."""
    from boostsim.build import fmi_headers_dir

    if compiler() is None:
        pytest.skip("no C compiler")
    return compile_host(HOST_SRC, tmp_path_factory.mktemp("chost") / "host", fmi_headers_dir())
