"""Assemble settled points into the schema's variables (shared by simulate, bifurcation and map)."""

from __future__ import annotations

import numpy as np

from geardyn import schema
from geardyn.analysis.attractor import PointBatch

#: the row variables held as PaddedSamples
SAMPLED = ("poincare_x", "poincare_v")


def stack_points(points: np.ndarray, samples: int, lead_dims: tuple[str, ...]) -> dict:
    """Data variables for an object array of PointResult with shape = lead dims."""
    shape = points.shape
    out = {}
    for name, values in PointBatch.from_points(points.ravel()).fields().items():
        if name == "final_state":
            continue
        dims = lead_dims + (schema.PAIR, schema.SAMPLE)[:values.ndim - 1]
        if name in SAMPLED:
            values = values[:, :, :samples]
        out[name] = (dims, values.reshape(shape + values.shape[1:]), schema.attrs(name))
    return out


def final_states(points: np.ndarray) -> np.ndarray:
    """(lead..., n_state) final states of an object array of PointResult."""
    return np.array([r.final_state for r in points.ravel()]).reshape(points.shape + (-1,))


def filled_columns(samples: np.ndarray) -> np.ndarray:
    """(...): how many leading columns of each (..., nm, samples) block hold a number: one
    past its last column with a number in any mesh (0 if none)."""
    has_number = ~np.isnan(samples).all(axis=-2)
    last = has_number.shape[-1] - np.argmax(has_number[..., ::-1], axis=-1)
    return np.where(has_number.any(axis=-1), last, 0)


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

    def keep(self, k: int, samples: np.ndarray, filled: int) -> None:
        """Point k's samples (nm, samples), of which the first `filled` columns are kept."""
        self.pieces[k] = samples[:, :filled].copy()

    def __array__(self, dtype=None, copy=None):
        dense = np.full(self.shape, np.nan)
        for k, piece in enumerate(self.pieces):
            if piece is not None:
                dense[k, :, :piece.shape[1]] = piece
        return dense if dtype is None else dense.astype(dtype, copy=False)

    @property
    def nbytes(self) -> int:
        return sum(piece.nbytes for piece in self.pieces if piece is not None)


class RowBlock:
    """The arrays of a row group's rows, filled one x at a time as its chains reach it.

    ``put(k, batch)`` takes the PointBatch of every row's point k (member c is row c's) in
    array operations; :meth:`rows` gives per row what :func:`stack_points` (with lead
    dims ``(x,)``) and :func:`final_states` give for its points, the same values. So a row
    group holds one compact block of arrays, not one Python object per point (parameter
    maps, whose finished rows stream to a store), and the sigma_n points without their NaN
    padding (PaddedSamples: ``np.asarray`` makes them dense). Strings stay Python strings
    (the store checks their width).
    """

    def __init__(self, rows: int, n: int, samples: int):
        self.n_rows, self.n, self.samples = int(rows), int(n), int(samples)
        self.arrays: dict | None = None

    def put(self, k: int, batch: PointBatch) -> None:
        """Point `k` (0 <= k < n) of every row."""
        values = batch.fields()
        if self.arrays is None:
            self.arrays = {}
            for name, v in values.items():
                if name in SAMPLED:
                    self.arrays[name] = [PaddedSamples(self.n, v.shape[1], self.samples) for _ in range(self.n_rows)]
                else:
                    self.arrays[name] = np.empty((self.n_rows, self.n) + v.shape[1:], dtype=v.dtype)
        for name, v in values.items():
            if name in SAMPLED:
                v = v[:, :, :self.samples]
                for row, samples, filled in zip(self.arrays[name], v, filled_columns(v).tolist()):
                    row.keep(k, samples, filled)
            else:
                self.arrays[name][:, k] = v

    def rows(self) -> list[dict | None]:
        """Per row, its arrays over x (None before the first put)."""
        if self.arrays is None:
            return [None] * self.n_rows
        return [{name: values[c] for name, values in self.arrays.items()} for c in range(self.n_rows)]
