"""Coexisting attractors from up and down continuation sweeps.

:func:`coexistence_intervals` compares one up and one down sweep of one mesh;
:func:`add_coexistence` adds the result to a sweep dataset in the schema's two forms,
the same for bifurcation diagrams and parameter maps: intervals on the ``interval``
dimension (``coexistence_start``, ``_end``, ``_pair``, ``_up``, ``_down``, and for maps
``coexistence_row``) and the boolean mask ``coexist`` over the sweep's points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from geardyn import schema
from geardyn.schema import COEXISTENCE_TOLERANCE, Motion, MotionKind


@dataclass(frozen=True)
class Coexistence:
    """One parameter interval where the up and down sweeps of a mesh differ."""

    pair: str
    start: float
    end: float
    up_motion: str
    down_motion: str


def _differs(up_label: str, down_label: str, up_x: np.ndarray, down_x: np.ndarray, tolerance: float) -> bool:
    if up_label != down_label:
        return True
    a, b = np.sort(up_x[np.isfinite(up_x)]), np.sort(down_x[np.isfinite(down_x)])
    if a.size == 0 or b.size == 0 or a.size != b.size:
        return a.size != b.size
    return bool(np.abs(a - b).max() > tolerance)


def _kinds(labels, kinds):
    if kinds is not None:
        return [str(k) for k in kinds]
    return [Motion.from_label(str(lab)).kind.value for lab in labels]


def coexistence_intervals(values: np.ndarray, up_motion: np.ndarray, down_motion: np.ndarray,
                          up_points: np.ndarray, down_points: np.ndarray, pair: str,
                          tolerance: float = COEXISTENCE_TOLERANCE, up_kind=None, down_kind=None
                          ) -> list[Coexistence]:
    """Parameter ranges where the up and down sweeps sit on different periodic attractors.

    Parameters
    ----------
    values : (P,) array
        Parameter values (any order).
    up_motion, down_motion : (P,) arrays of str
        ``n-p-q`` labels of each sweep.
    up_points, down_points : (P, S) arrays
        sigma_n x of each sweep.
    pair : str
        The mesh, copied into the result.
    tolerance : float
        sigma_n points farther apart than this belong to different attractors.
    up_kind, down_kind : (P,) arrays of str, optional
        ``motion_kind`` of each sweep (read from the labels when not given).

    Returns
    -------
    list of Coexistence
        Runs of consecutive differing values, labelled at their first value.

    Notes
    -----
    Two periodic attractors differ when their labels differ or their sorted sigma_n
    points differ in number or by more than `tolerance`. Only points where both sweeps
    found a periodic motion are compared (kind ``periodic``): samples of a motion without
    a period never coincide, so comparing them would report noise as coexistence.

    Examples
    --------
    >>> rows = coexistence_intervals([0.1, 0.2, 0.3], ["1-0-0", "1-0-0", "chaos"], ["1-0-0", "1-1-0", "1-1-0"],
    ...                              [[1.0], [1.0], [0.2]], [[1.0], [0.5], [0.4]], "12")
    >>> [(r.start, r.end, r.up_motion, r.down_motion) for r in rows]
    [(0.2, 0.2, '1-0-0', '1-1-0')]
    """
    order = np.argsort(values)
    vals = np.asarray(values, dtype=float)[order]
    up_k, down_k = _kinds(up_motion, up_kind), _kinds(down_motion, down_kind)
    up_points, down_points = np.asarray(up_points, dtype=float), np.asarray(down_points, dtype=float)
    diff = np.zeros(len(vals), dtype=bool)
    periodic = MotionKind.PERIODIC.value
    for i, k in enumerate(order):
        if up_k[k] != periodic or down_k[k] != periodic:
            continue
        diff[i] = _differs(str(up_motion[k]), str(down_motion[k]), up_points[k], down_points[k], tolerance)
    intervals = []
    i = 0
    while i < len(vals):
        if diff[i]:
            j = i
            while j + 1 < len(vals) and diff[j + 1]:
                j += 1
            k = order[i]
            intervals.append(Coexistence(pair, float(vals[i]), float(vals[j]), str(up_motion[k]), str(down_motion[k])))
            i = j + 1
        else:
            i += 1
    return intervals


def add_coexistence(ds, tolerance: float = COEXISTENCE_TOLERANCE):
    """A sweep dataset with its coexistence intervals and mask (schema variables).

    Works on a bifurcation diagram (dims direction, parameter, pair, ...) and on a
    parameter map (direction, y, x, pair, ...; rows not completely written in both
    directions are skipped). With a single direction the intervals are empty and the
    mask is all False.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of bifurcation or parameter_map.
    tolerance : float
        See :func:`coexistence_intervals`.

    Returns
    -------
    xarray.Dataset
        A copy with ``coexistence_*`` on ``interval`` and ``coexist``.
    """
    is_map = "x_parameter" in ds.attrs
    xp = ds.attrs["x_parameter"] if is_map else ds.attrs["parameter"]
    yp = ds.attrs["y_parameter"] if is_map else None
    xs = ds[xp].values
    pairs = [str(p) for p in ds[schema.PAIR].values]
    mask_dims = ((yp,) if is_map else ()) + (xp, schema.PAIR)
    mask = np.zeros(tuple(ds.sizes[d] for d in mask_dims), dtype=bool)
    rows = []
    directions = [str(d) for d in ds[schema.DIRECTION].values]
    if "up" in directions and "down" in directions:
        n_rows = ds.sizes[yp] if is_map else 1
        done = ds["row_done"].all(schema.DIRECTION).values if "row_done" in ds else np.ones(n_rows, dtype=bool)
        has_kind = "motion_kind" in ds
        # only the variables compared, one row at a time: a map read lazily from its store
        # (parameter_map with store=, open_map(lazy=True)) is never loaded whole here
        needed = ds[["motion", "poincare_x"] + (["motion_kind"] if has_kind else [])]
        for r in range(n_rows):
            if not done[r]:
                continue
            row = (needed.isel({yp: r}) if is_map else needed).load()
            u_row, d_row = row.sel(direction="up"), row.sel(direction="down")
            for k, pair in enumerate(pairs):
                u, d = u_row.isel(pair=k), d_row.isel(pair=k)
                found = coexistence_intervals(
                    xs, u["motion"].values, d["motion"].values, u["poincare_x"].values, d["poincare_x"].values, pair,
                    tolerance, u["motion_kind"].values if has_kind else None,
                    d["motion_kind"].values if has_kind else None)
                for c in found:
                    inside = (xs >= c.start) & (xs <= c.end)
                    if is_map:
                        mask[r, :, k] |= inside
                    else:
                        mask[:, k] |= inside
                    rows.append((c, float(ds[yp].values[r]) if is_map else None))
    out = ds.drop_vars([v for v in ds.data_vars if v.startswith("coexistence_") or v == "coexist"])
    out = out.drop_dims([schema.INTERVAL], errors="ignore")
    out["coexist"] = (mask_dims, mask, schema.attrs("coexist", tolerance=tolerance))
    out["coexistence_start"] = ((schema.INTERVAL,), np.array([c.start for c, _ in rows], dtype=float),
                                schema.attrs("coexistence_start"))
    out["coexistence_end"] = ((schema.INTERVAL,), np.array([c.end for c, _ in rows], dtype=float),
                              schema.attrs("coexistence_end"))
    for name, get in (("coexistence_pair", lambda c: c.pair), ("coexistence_up", lambda c: c.up_motion),
                      ("coexistence_down", lambda c: c.down_motion)):
        out[name] = ((schema.INTERVAL,), np.array([get(c) for c, _ in rows], dtype=object), schema.attrs(name))
    if is_map:
        out["coexistence_row"] = ((schema.INTERVAL,), np.array([y for _, y in rows], dtype=float),
                                  schema.attrs("coexistence_row", long_name=f"value of {yp} (the row) of the interval"))
    return out
