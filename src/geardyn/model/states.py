"""Initial states of a system: the static equilibrium, or a given state, in either form."""

from __future__ import annotations

import numpy as np

from geardyn.errors import GeardynInputError
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.reduced import to_reduced


def initial_state(system: DimensionlessSystem, form: str, state=None) -> np.ndarray:
    """State vector of the chosen form: the mean static equilibrium unless given.

    Parameters
    ----------
    system : DimensionlessSystem
    form : {"reduced", "full"}
    state : None, "static", or array
        A full state (positions then velocities of every coordinate) or, for the
        reduced form, a reduced state.

    Returns
    -------
    numpy.ndarray
        The state vector of `form`.

    Raises
    ------
    GeardynInputError
        For a state of the wrong size or with non-finite values.

    Examples
    --------
    >>> import geardyn
    >>> initial_state(geardyn.load("single-pair"), "reduced", [1.3, 0.2]).tolist()
    [1.3, 0.2]
    """
    n_full = 2 * len(system.coordinate_labels)
    if state is None or (isinstance(state, str) and state == "static"):
        full = system.static_state()
    else:
        full = np.asarray(state, dtype=float)
        if not np.isfinite(full).all():
            raise GeardynInputError("initial_state", "non-finite", "must contain finite numbers")
        if form == "reduced" and full.size == n_full - 2:
            return full.copy()
        if full.size != n_full:
            raise GeardynInputError("initial_state", f"{full.size} values",
                                    f"must have {n_full} values (positions then velocities of {', '.join(system.coordinate_labels)})")
    return to_reduced(full, system, 0.0) if form == "reduced" else full
