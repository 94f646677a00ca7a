"""The design of a study: which values each run takes.

Each block of ``vary`` gives a list of points (quantity -> value): the grid its
cartesian product, each group of paired lists its entries taken together, the random
block its seeded samples. The study's runs are the product of the blocks present, in
the order grid, paired groups, random (the last varies fastest).
"""
from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from .spec import Study


def grid_points(grid: dict[str, list]) -> list[dict[str, Any]]:
    names = list(grid)
    return [dict(zip(names, combination)) for combination in itertools.product(*grid.values())]


def paired_points(paired: dict[str, list]) -> list[dict[str, Any]]:
    names = list(paired)
    return [dict(zip(names, entry)) for entry in zip(*paired.values())]


def random_points(random: dict) -> list[dict[str, Any]]:
    """``samples`` draws from numpy's PCG64 generator seeded with ``seed``; the
    quantities are drawn one after the other in the order written, so a seed gives
    the same design on any machine and numpy version with the same bit generator."""
    rng = np.random.default_rng(random["seed"])
    n = random["samples"]
    columns: dict[str, np.ndarray] = {}
    for name, dist in random["quantities"].items():
        kind = dist["distribution"]
        if kind == "uniform":
            columns[name] = rng.uniform(dist["low"], dist["high"], n)
        elif kind == "log_uniform":
            columns[name] = np.exp(rng.uniform(np.log(dist["low"]), np.log(dist["high"]), n))
        else:
            columns[name] = rng.normal(dist["mean"], dist["std"], n)
    return [{name: float(values[i]) for name, values in columns.items()} for i in range(n)]


def design_points(study: Study) -> list[dict[str, Any]]:
    """Every run's varied values, in run order."""
    blocks = []
    if study.grid:
        blocks.append(grid_points(study.grid))
    for group in study.paired:
        blocks.append(paired_points(group))
    if study.random:
        blocks.append(random_points(study.random))
    return [{k: v for part in combination for k, v in part.items()} for combination in itertools.product(*blocks)]


def dimensions(study: Study) -> list[str]:
    """The axes of a deterministic design: each grid quantity, and the first quantity
    of each paired group (its lists move together, so they are one axis)."""
    return list(study.grid) + [next(iter(group)) for group in study.paired]
