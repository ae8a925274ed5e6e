"""Continuation chains: a parameter stepped through values, each point starting from
the previous point's final state, so that coexisting attractors (hysteresis) show.

A *chain group* is several chains that step through the same values at the same time
(for example the rows of a parameter map, which differ in another parameter). They
are integrated as one ensemble, but every member evolves independently, so the
numbers do not depend on how chains are grouped or which executor runs them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from geardyn.analysis.attractor import PointBatch, PointResult, omega_max, settle_batch
from geardyn.model.states import initial_state
from geardyn.options import SolverOptions
from geardyn.model.dimensionless import DimensionlessSystem


@dataclass
class ChainGroup:
    """Chains that share the swept values; `rows` are each chain's fixed overrides."""

    system: DimensionlessSystem
    parameter: str
    values: np.ndarray                   # in the order they are visited
    rows: list[dict] = field(default_factory=lambda: [{}])
    config: SolverOptions = SolverOptions()
    form: str = "reduced"
    key: object = None                   # caller's label (row index, direction, ...)


def _changes_step(parameter: str) -> bool:
    """Only stiffnesses (k_gx, k_nj; not the variation k_a) move the linear modes, hence the step."""
    return parameter.startswith("k_") and parameter != "k_a"


def run_group(group: ChainGroup, progress: Callable[[int], None] | None = None,
              sink: Callable[[int, PointBatch], None] | None = None) -> list[list[PointResult]]:
    """Results[chain][value index] for every chain of the group.

    With `sink`, the points of every chain at each value are handed over together as
    ``sink(value index, batch)`` (a PointBatch, member c being chain c) and not kept (the
    lists returned are empty)."""
    chains = [group.system.with_params(**row) for row in group.rows]
    compiled = chains[0].compile(group.form)
    states = np.stack([initial_state(s, group.form) for s in chains], axis=1)
    results: list[list[PointResult]] = [[] for _ in chains]
    base_columns = np.stack([s.compile(group.form).column for s in chains], axis=1)
    fastest = np.array([omega_max(s) for s in chains])
    for k, value in enumerate(group.values):
        if group.parameter == "omega":
            # omega is one row of the parameter block: no need to rebuild the system
            columns = base_columns.copy()
            columns[compiled.layout.omega] = float(value)
            points = None
        else:
            points = [s.with_params(**{group.parameter: float(value)}) for s in chains]
            columns = np.stack([p.compile(group.form).column for p in points], axis=1)
            if _changes_step(group.parameter):
                fastest = np.array([omega_max(p) for p in points])
        settled = settle_batch(compiled, columns, states, fastest, group.config, form=group.form)
        if sink is not None:
            sink(k, settled)
        else:
            for c, chain in enumerate(results):
                chain.append(settled.point(c))
        failed = settled.failed
        states[:, ~failed] = settled.final_state[~failed].T
        for c in np.flatnonzero(failed):
            # a diverged point is flagged; the next one restarts from the static state
            point = points[c] if points is not None else chains[c].with_params(omega=float(value))
            states[:, c] = initial_state(point, group.form)
        if progress is not None:
            progress(len(chains))
    return results
