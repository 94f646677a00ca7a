"""Railway traction co-simulation: FMI FMUs of a light-rail traction system
(Uyulan et al. 2017) and a Python master algorithm that steps them.

The names below are imported on first use (PEP 562), so ``import orchestrator`` and
the command line's ``list`` and ``validate`` do not pay for pandas, matplotlib or dask.
"""
from importlib import import_module

from .version import __version__

#: public name -> the module that defines it
_EXPORTS = {
    "MODEL_IDENTIFIERS": ".fmus", "copy_fmus": ".fmus", "fmu_dir": ".fmus", "fmu_path": ".fmus",
    "fmu_paths": ".fmus",
    "FMULoadError": ".errors", "ScenarioError": ".errors", "SimulationError": ".errors",
    "Result": ".results",
    "load_ssp": ".ssp",
    "export_ssp": ".api", "run": ".api", "validate": ".api",
    "study": ".studies",
}

__all__ = ["MODEL_IDENTIFIERS", "copy_fmus", "fmu_dir", "fmu_path", "fmu_paths",
           "run", "validate", "Result", "ScenarioError", "SimulationError", "FMULoadError",
           "export_ssp", "load_ssp", "study"]


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(module, __name__), name)
    globals()[name] = value  # found directly next time
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
