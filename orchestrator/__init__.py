"""Railway traction co-simulation: FMI FMUs of a light-rail traction system
(Uyulan et al. 2017) and a Python master algorithm that steps them."""
from .version import __version__
from .fmus import MODEL_IDENTIFIERS, copy_fmus, fmu_dir, fmu_path, fmu_paths
from .errors import FMULoadError, ScenarioError, SimulationError
from .results import Result
from .ssp import load_ssp
from .api import export_ssp, run, validate
from .studies import study

__all__ = ["MODEL_IDENTIFIERS", "copy_fmus", "fmu_dir", "fmu_path", "fmu_paths",
           "run", "validate", "Result", "ScenarioError", "SimulationError", "FMULoadError",
           "export_ssp", "load_ssp", "study"]
