"""Shared test fixtures. The FMUs under test are the installed package's
(``orchestrator/fmus/``) or, when ``TRACTION_FMU_DIR`` is set, a build folder's."""
from __future__ import annotations

import pytest

from orchestrator.fmus import ALL_IDENTIFIERS, fmu_path as _fmu_path


@pytest.fixture(params=ALL_IDENTIFIERS)
def model_identifier(request) -> str:
    """Each built-in model identifier in turn (the four contract FMUs, the utility
    SignalSource and the supply network TractionNetwork)."""
    return request.param


@pytest.fixture
def fmu_path():
    """Function giving the path of a built-in FMU by model identifier."""
    return _fmu_path


@pytest.fixture(autouse=True)
def _fmpy_logger_target_alive():
    """fmpy forwards every FMU log message to one process-wide Python callback, the one
    registered last; ``fmpy.simulate_fmu(logger=...)`` registers one that is freed when
    it returns. Point it back at fmpy's console printer after each test, so a later
    FMU never logs into freed memory and capsys sees the FMUs' messages."""
    yield
    from orchestrator.adapters.logger import restore_default_fmu_logger
    restore_default_fmu_logger()
