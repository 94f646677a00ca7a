"""System Structure Packages (SSP 1.0): write a built system for other co-simulation
masters (:mod:`.writer`), and read an ``.ssp`` back into a scenario document this
orchestrator runs (:mod:`.reader`). Exporting a scenario goes through
:func:`orchestrator.api.export_ssp`, which builds and checks the system first."""
from .common import NS, PARAMETER_SET, SspError, schema_errors
from .reader import load_ssp, parameter_set_for_fmpy
from .writer import build_ssd, write_ssp

__all__ = ["NS", "PARAMETER_SET", "SspError", "schema_errors", "load_ssp", "parameter_set_for_fmpy", "build_ssd", "write_ssp"]
