"""The backlash design chart (geardyn.sweeps.design): safe region over speed and backlash."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from geardyn.plots._common import FULL_WIDTH, IRREGULAR_COLOR, cell_edges, check_path, finish, new_figure, style

__all__ = ["design_chart", "CATEGORIES"]

#: what each cell is coloured by: the first reason in this order that applies
CATEGORIES = (("safe", "safe", "#4daf4a"),
              ("overload", "K_vmax over the limit", "#ff9f1c"),
              ("back_impact", "back-flank impact", "#1f5fbf"),
              ("irregular", "irregular motion", IRREGULAR_COLOR),
              ("failed", "failed", "#f2e94e"))


def categories(ds: Any) -> np.ndarray:
    """Per (backlash, rpm) cell, the index into CATEGORIES that colours it.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.backlash_design` result.

    Returns
    -------
    ndarray of int
        0 safe, else the most serious reason: failed (4) > irregular (3) > back-flank
        impact (2) > overload (1).

    Raises
    ------
    KeyError
        `ds` lacks one of the verdict variables (not a design chart).

    Examples
    --------
    >>> import xarray as xr
    >>> dims = ("backlash_um", "rpm")
    >>> ds = xr.Dataset({"safe": (dims, [[True, False]]), "overload": (dims, [[False, True]]),
    ...                  "back_impact": (dims, [[False, True]]), "irregular": (dims, [[False, False]]),
    ...                  "failed": (dims, [[False, False]])})
    >>> categories(ds).tolist()
    [[0, 2]]
    """
    code = np.zeros(ds["safe"].shape, dtype=int)
    for k, (name, _, _) in enumerate(CATEGORIES[1:], start=1):
        code = np.where(ds[name].values.astype(bool), k, code)
    return np.where(ds["safe"].values.astype(bool), 0, code)


def design_chart(ds: Any, path: Any = None, *, width: float = FULL_WIDTH, height: float = 3.4) -> Figure:
    """The design chart: cells over speed (rpm, x) and half backlash (um, y) coloured safe /
    overload / back-flank impact / irregular / failed, the recommended backlash band
    hatched, dimensionless omega on the top axis and b on the right.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.backlash_design` result.
    path : path, optional
        Where to save (PNG, SVG or PDF).
    width, height : float
        Figure size, inches.

    Returns
    -------
    Figure
        The figure.

    Raises
    ------
    GeardynInputError
        A `path` whose suffix is not .png, .svg or .pdf.

    Examples
    --------
    >>> import xarray as xr
    >>> dims = ("backlash_um", "rpm")
    >>> ds = xr.Dataset({"safe": (dims, [[True, False], [True, True]]), "overload": (dims, [[False, True], [False, False]]),
    ...                  "back_impact": (dims, [[False, False], [False, False]]),
    ...                  "irregular": (dims, [[False, False], [False, False]]),
    ...                  "failed": (dims, [[False, False], [False, False]])},
    ...                 coords={"backlash_um": [20.0, 40.0], "rpm": [500.0, 900.0],
    ...                         "b": ("backlash_um", [0.4, 0.8]), "omega": ("rpm", [0.68, 1.23])},
    ...                 attrs={"recommended_min_um": 40.0, "recommended_max_um": 40.0, "kv_limit": 1.5,
    ...                        "torque_nm": 800.0, "rpm_gear": "1", "system": "locomotive"})
    >>> fig = design_chart(ds)
    >>> fig.axes[0].get_xlabel()
    'speed of gear 1 (rpm)'
    """
    target = check_path(path)
    rpm, um = ds["rpm"].values, ds["backlash_um"].values
    code = categories(ds)
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        cmap = ListedColormap([c for _, _, c in CATEGORIES])
        norm = BoundaryNorm(np.arange(len(CATEGORIES) + 1) - 0.5, len(CATEGORIES))
        ax.pcolormesh(cell_edges(rpm), cell_edges(um), code, cmap=cmap, norm=norm, edgecolors="white",
                      linewidth=0.3)
        lo, hi = ds.attrs.get("recommended_min_um", np.nan), ds.attrs.get("recommended_max_um", np.nan)
        handles = [Patch(facecolor=c, label=label) for k, (_, label, c) in enumerate(CATEGORIES)
                   if k == 0 or (code == k).any()]
        if lo == lo:
            edges = cell_edges(um)
            k0, k1 = int(np.searchsorted(um, lo)), int(np.searchsorted(um, hi))
            ax.axhspan(edges[k0], edges[k1 + 1], facecolor="none", edgecolor="black", hatch="///", linewidth=1.2)
            handles.append(Patch(facecolor="none", edgecolor="black", hatch="///",
                                 label=f"recommended: {lo:g} to {hi:g} um"))
        ax.set_xlabel(f"speed of gear {ds.attrs.get('rpm_gear', '')} (rpm)")
        ax.set_ylabel(r"half backlash B ($\mu$m)")
        title = f"{ds.attrs.get('system', '')}: {ds.attrs.get('torque_nm', float('nan')):.4g} N m, " \
                f"K$_{{v\\max}}$ < {ds.attrs.get('kv_limit', float('nan')):.3g}"
        ax.set_title(title, loc="left")
        if "omega" in ds and len(rpm) > 1:
            w = ds["omega"].values
            f = w[-1] / rpm[-1]
            top = ax.secondary_xaxis("top", functions=(lambda r: r * f, lambda x: x / f))
            top.set_xlabel(r"$\omega$", fontsize="small")
        if "b" in ds and len(um) > 1 and um[-1] > 0:
            g = ds["b"].values[-1] / um[-1]
            right = ax.secondary_yaxis("right", functions=(lambda u: u * g, lambda b: b / g))
            right.set_ylabel("$b$", fontsize="small")
        fig.legend(handles=handles, loc="outside right upper", fontsize="small", frameon=False)
        return finish(fig, target)
