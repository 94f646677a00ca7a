"""Railway knowledge of the results: which component plays which role, the summary
KPIs (:mod:`.kpis`), the energy audit (:mod:`.energy`) and the paper's figures 4 to 18
(:mod:`.figures`)."""
