"""Shared test fixtures. The FMUs under test are the installed package's
(``orchestrator/fmus/``) or, when ``TRACTION_FMU_DIR`` is set, a build folder's."""
from __future__ import annotations

import pytest

from orchestrator.fmus import ALL_IDENTIFIERS, fmu_path as _fmu_path


@pytest.fixture(params=ALL_IDENTIFIERS)
def model_identifier(request) -> str:
    """Each built-in model identifier in turn (the four contract FMUs of a train, the
    line-operation Driver, the utility SignalSource and the supply network
    TractionNetwork)."""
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


#: Fixtures that run a whole shipped scenario, build another tool's FMU or start a
#: browser or a cluster: every test that uses one is slow (the others are marked one by one).
SLOW_FIXTURES = frozenset({
    "paper1", "realistic1", "paper2", "realistic2",            # tests/scenarios/
    "paper1_ssp", "paper1_jacobi",                              # tests/interop/test_ssp.py
    "twin_fmu", "paper2_runs",                                  # tests/interop/test_twin.py
    "containers", "container_runs",                             # tests/interop/test_fmucontainer.py
    "windows_tools",                                            # tests/fmus/test_windows_binaries.py
    "browser", "external_scheduler",
})


def pytest_collection_modifyitems(items):
    slow = pytest.mark.slow
    for item in items:
        if SLOW_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(slow)
