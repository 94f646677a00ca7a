"""Studies: one scenario run many times over varied quantities (grid, paired lists,
seeded random samples), on this machine's cores or a Dask cluster, resumable, with
a table of KPIs and plots. Modules: ``spec`` (the study file and its checks),
``samples`` (the design), ``runs`` (one run: resolve, key, execute), ``kpis``,
``execute`` (sequential or Dask), ``table``, ``plots``, ``api`` (:func:`study`)."""
from .api import study
from .load import load_study
from .spec import builtin_studies

__all__ = ["study", "load_study", "builtin_studies"]
