"""Shared test fixtures. The FMUs under test are the installed package's
(``orchestrator/fmus/``) or, when ``TRACTION_FMU_DIR`` is set, a build folder's."""
from __future__ import annotations

import pytest

from orchestrator.fmus import MODEL_IDENTIFIERS, fmu_path as _fmu_path


@pytest.fixture(params=MODEL_IDENTIFIERS)
def model_identifier(request) -> str:
    """Each built-in model identifier in turn."""
    return request.param


@pytest.fixture
def fmu_path():
    """Function giving the path of a built-in FMU by model identifier."""
    return _fmu_path
