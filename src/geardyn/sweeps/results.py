"""Assemble PointResults into the schema's variables (shared by simulate, bifurcation and map)."""

from __future__ import annotations

import numpy as np

from geardyn import schema
from geardyn.analysis.attractor import PointResult

#: variable name -> (extractor, has pair dimension)
FIELDS = {
    "period": (lambda r: r.period, True),
    "impacts_drive": (lambda r: r.impacts_drive, True),
    "impacts_back": (lambda r: r.impacts_back, True),
    "impact_state": (lambda r: r.impact_state, True),
    "kv_max": (lambda r: r.kv_max, True),
    "kv_min": (lambda r: r.kv_min, True),
    "lyapunov": (lambda r: r.lyapunov, False),
    "transient_periods": (lambda r: r.transient_periods, False),
    "record_periods": (lambda r: r.record_periods, False),
    "steps_per_period": (lambda r: r.steps_per_period, False),
}
#: string variables per mesh, rendered from the typed motions at this edge
LABELS = {"motion": lambda r: r.motion, "motion_nti": lambda r: r.motion_nti, "motion_kind": lambda r: r.motion_kind}


def stack_points(points: np.ndarray, pairs: list[str], samples: int, lead_dims: tuple[str, ...]) -> dict:
    """Data variables for an object array of PointResult with shape = lead dims."""
    shape = points.shape
    nm = len(pairs)
    out = {}
    flat = points.ravel()
    for name, (get, per_pair) in FIELDS.items():
        values = np.array([get(r) for r in flat])
        if per_pair:
            out[name] = (lead_dims + (schema.PAIR,), values.reshape(shape + (nm,)), schema.attrs(name))
        else:
            out[name] = (lead_dims, values.reshape(shape), schema.attrs(name))
    for name, get in LABELS.items():
        out[name] = (lead_dims + (schema.PAIR,), np.array([get(r) for r in flat], dtype=object).reshape(shape + (nm,)),
                     schema.attrs(name))
    out["status"] = (lead_dims, np.array([r.status for r in flat], dtype=object).reshape(shape), schema.attrs("status"))
    px = np.array([r.poincare_x[:, :samples] for r in flat]).reshape(shape + (nm, samples))
    pv = np.array([r.poincare_v[:, :samples] for r in flat]).reshape(shape + (nm, samples))
    out["poincare_x"] = (lead_dims + (schema.PAIR, schema.SAMPLE), px, schema.attrs("poincare_x"))
    out["poincare_v"] = (lead_dims + (schema.PAIR, schema.SAMPLE), pv, schema.attrs("poincare_v"))
    return out


def final_states(points: np.ndarray) -> np.ndarray:
    """(lead..., n_state) final states of an object array of PointResult."""
    return np.array([r.final_state for r in points.ravel()]).reshape(points.shape + (-1,))


class PaddedSamples:
    """The sigma_n points (n, nm, samples) of a row, kept without their NaN padding.

    A point's samples are its last recorded periods, NaN after them; a periodic point
    records 16 periods of the 256 samples, so as dense arrays the padding is most of a
    row group's memory. Each point keeps only the columns up to its last one with a
    number; ``np.asarray`` gives the dense array back when the row is written, the same
    bits (the padding is numpy's NaN, as in the recorded points).
    """

    def __init__(self, n: int, nm: int, samples: int):
        self.shape = (int(n), int(nm), int(samples))
        self.pieces: list[np.ndarray | None] = [None] * self.shape[0]

    def __setitem__(self, k: int, samples: np.ndarray) -> None:
        samples = np.asarray(samples, dtype=np.float64)
        filled = np.flatnonzero(~np.isnan(samples).all(axis=0))
        self.pieces[k] = samples[:, :filled[-1] + 1].copy() if filled.size else samples[:, :0].copy()

    def __array__(self, dtype=None, copy=None):
        dense = np.full(self.shape, np.nan)
        for k, piece in enumerate(self.pieces):
            if piece is not None:
                dense[k, :, :piece.shape[1]] = piece
        return dense if dtype is None else dense.astype(dtype, copy=False)

    @property
    def nbytes(self) -> int:
        return sum(piece.nbytes for piece in self.pieces if piece is not None)


#: the row variables held as PaddedSamples
SAMPLED = ("poincare_x", "poincare_v")


class RowBuffer:
    """The arrays of one row of points, filled point by point as its chain reaches them.

    ``arrays`` holds what :func:`stack_points` (with lead dims ``(x,)``) and
    :func:`final_states` give for the row's points, the same values, but a point's
    PointResult can be dropped as soon as it is put: a row group keeps one compact block
    of arrays per row, not one Python object per point (parameter maps, whose finished
    rows stream to a store), and the sigma_n points without their NaN padding
    (PaddedSamples: ``np.asarray`` makes them dense). Strings stay Python strings (the
    store checks their width).
    """

    def __init__(self, n: int, samples: int):
        self.n, self.samples = int(n), int(samples)
        self.arrays: dict | None = None

    def _values(self, r: PointResult) -> dict:
        out = {name: get(r) for name, (get, _) in FIELDS.items()}
        out.update({name: get(r) for name, get in LABELS.items()})
        out["status"] = r.status
        out["poincare_x"] = r.poincare_x[:, :self.samples]
        out["poincare_v"] = r.poincare_v[:, :self.samples]
        out["final_state"] = r.final_state
        return out

    def put(self, k: int, r: PointResult) -> None:
        """Point `k` of the row (0 <= k < n) is `r`."""
        values = self._values(r)
        if self.arrays is None:
            self.arrays = {}
            for name, v in values.items():
                a = np.asarray(v)
                if name in SAMPLED:
                    self.arrays[name] = PaddedSamples(self.n, a.shape[0], self.samples)
                    continue
                dtype = object if a.dtype.kind in "OUS" else (np.int64 if a.dtype.kind in "iub" else np.float64)
                self.arrays[name] = np.empty((self.n,) + a.shape, dtype=dtype)
        for name, v in values.items():
            self.arrays[name][k] = v
