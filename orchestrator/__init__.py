"""Railway traction co-simulation: FMI FMUs of a light-rail traction system
(Uyulan et al. 2017) and a Python master algorithm that steps them."""
from .fmus import MODEL_IDENTIFIERS, copy_fmus, fmu_dir, fmu_path, fmu_paths
from .api import run, validate
from .results import Result
from .scenario import ScenarioError
from .master import SimulationError
from .ssp import export_ssp, load_ssp
from .studies import study

__all__ = ["MODEL_IDENTIFIERS", "copy_fmus", "fmu_dir", "fmu_path", "fmu_paths",
           "run", "validate", "Result", "ScenarioError", "SimulationError", "export_ssp", "load_ssp",
           "study"]
__version__ = "0.1.0"
