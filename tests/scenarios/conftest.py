"""The whole-scenario runs the scenario tests share, each made once per test session."""
from __future__ import annotations

import pytest

import orchestrator


@pytest.fixture(scope="session")
def paper1(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper1")
    return orchestrator.run("paper1", out_dir=out)


@pytest.fixture(scope="session")
def realistic1(tmp_path_factory):
    return orchestrator.run("realistic1", out_dir=tmp_path_factory.mktemp("realistic1"), plots=False)
