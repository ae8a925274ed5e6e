"""Branches of periodic orbits: stable solid, unstable dashed, located events marked.

- `branch_diagram`: one or more `continuation` results against their parameter,
  optionally over the sigma_n points (or K_vmax) of a brute-force `bifurcation` sweep;
- `draw_boundary_curves` / `motion_map_with_curves`: `bifurcation_curve` results drawn
  over the (omega, b) motion maps.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from geardyn.errors import GeardynInputError
from geardyn.plots._common import (FULL_WIDTH, as_label, check_path, finish, mark_backlash, new_figure,
                                   param_label, style)

#: event kind -> (marker, face colour, legend text)
EVENT_MARKERS = {"SN": ("o", "#ffffff", "saddle-node (SN)"), "PD": ("s", "#1f4fd6", "period doubling (PD)"),
                 "NS": ("D", "#2ca02c", "Neimark-Sacker (NS)"), "grazing": ("v", "#d62728", "grazing")}
QUANTITIES = ("section", "x_max", "x_min", "kv_max")
BRANCH_COLORS = ("#000000", "#1f4fd6", "#d62728", "#2ca02c", "#9467bd")


def _values(branch: xr.Dataset, quantity: str, pair: str) -> np.ndarray:
    if quantity == "section":
        return branch["orbit_state"].sel(state=f"x{pair}").values
    return branch[quantity].sel(pair=pair).values


def _segments(stable: np.ndarray):
    """(start, end, stable) runs, each sharing its end point with the next run."""
    out, start = [], 0
    for k in range(1, stable.size + 1):
        if k == stable.size or stable[k] != stable[start]:
            out.append((start, min(k, stable.size - 1), bool(stable[start])))
            start = k
    return out


def _with_events(b: xr.Dataset, param: str, quantity: str, pair: str):
    """Branch points and located events merged in arclength order: (p, y, stable).

    An event takes the stability of the point after it, so that a change of stability
    happens exactly at the located SN / PD / NS point."""
    s = list(b["arclength"].values)
    p = list(b[param].values)
    y = list(_values(b, quantity, pair))
    st = list(b["stable"].values.astype(bool))
    for k in range(b.sizes.get("event", 0)):
        se = float(b["event_arclength"].values[k])
        i = int(np.searchsorted(np.asarray(s), se))
        if quantity == "section":
            ye = float(b["event_state"].sel(state=f"x{pair}").values[k])
        else:
            ye = float(np.interp(se, b["arclength"].values, _values(b, quantity, pair)))
        s.insert(i, se)
        p.insert(i, float(b["event_value"].values[k]))
        y.insert(i, ye)
        st.insert(i, st[min(i, len(st) - 1)])
    return np.array(p), np.array(y), np.array(st)


def branch_diagram(branches: xr.Dataset | Sequence[xr.Dataset], pair: Any = None, path: Any = None, *,
                   quantity: str = "section", sweep: xr.Dataset | None = None, labels: bool = True,
                   width: float = FULL_WIDTH, height: float = 3.0) -> Figure:
    """Branches against their parameter: stable solid, unstable dashed, events marked.

    Parameters
    ----------
    branches : Dataset or list of Datasets
        `continuation` (or `period_doubling_branch`) results in the same parameter.
    pair : str, optional
        Mesh label (default: the first mesh).
    path : str or Path, optional
        Save the figure there (.png, .svg or .pdf).
    quantity : {"section", "x_max", "x_min", "kv_max"}
        "section" is x_j on sigma_n, comparable with a sweep's Poincare points.
    sweep : xarray.Dataset, optional
        A `bifurcation` Dataset of the same parameter, drawn underneath as grey points
        (its `poincare_x`, or its `kv_max` for quantity "kv_max").
    labels : bool
        Write each event's kind and parameter value next to its marker.
    width, height : float
        Figure size in inches.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        For datasets that are not continuation results, branches in different
        parameters, an unknown pair or quantity, or an unsupported suffix.

    Examples
    --------
    >>> import geardyn
    >>> branch = geardyn.continuation(geardyn.load("single-pair"), "omega", 0.58, 0.8, step=0.02)
    >>> fig = branch_diagram(branch)
    >>> sorted({line.get_linestyle() for line in fig.axes[0].get_lines() if len(line.get_xdata()) > 1})
    ['-', '--']
    """
    target = check_path(path)
    items = [branches] if isinstance(branches, xr.Dataset) else list(branches)
    if not items or any(not isinstance(b, xr.Dataset) or b.attrs.get("kind") != "continuation" for b in items):
        raise GeardynInputError("branches", type(branches).__name__, "must be continuation results")
    if quantity not in QUANTITIES:
        raise GeardynInputError("quantity", quantity, "must be one of " + ", ".join(QUANTITIES))
    param = items[0].attrs["parameter"]
    if any(b.attrs["parameter"] != param for b in items):
        raise GeardynInputError("branches", [b.attrs["parameter"] for b in items], "must share one parameter")
    pairs = [as_label(p) for p in items[0]["pair"].values]
    pair = pairs[0] if pair is None else as_label(pair)
    if pair not in pairs:
        raise GeardynInputError("pair", pair, "must be one of " + ", ".join(pairs))
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        if sweep is not None:
            _draw_sweep(ax, sweep, param, pair, quantity)
        seen_kinds = []
        for i, b in enumerate(items):
            color = BRANCH_COLORS[i % len(BRANCH_COLORS)]
            p, y, st = _with_events(b, param, quantity, pair)
            for s, e, stable in _segments(st):
                ax.plot(p[s:e + 1], y[s:e + 1], color=color, lw=1.1 if stable else 0.9,
                        ls="-" if stable else (0, (4, 2)), zorder=3)
            _draw_events(ax, b, param, pair, quantity, labels, seen_kinds)
        ax.set_xlabel(param_label(items[0], param))
        ax.set_ylabel({"section": rf"$x_{{{pair}}}$ on $\sigma_n$", "x_max": rf"max $x_{{{pair}}}$",
                       "x_min": rf"min $x_{{{pair}}}$", "kv_max": r"$K_{v\max}$"}[quantity])
        if quantity != "kv_max" and "backlash" in items[0]:
            gaps = items[0]["backlash"].sel(pair=pair).values
            if gaps.size and np.ptp(gaps) == 0:
                mark_backlash(ax, float(gaps[0]))
        handles = [Line2D([], [], color="black", lw=1.1, label="stable"),
                   Line2D([], [], color="black", lw=0.9, ls=(0, (4, 2)), label="unstable")]
        for kind in seen_kinds:
            m, c, text = EVENT_MARKERS[kind]
            handles.append(Line2D([], [], ls="", marker=m, markerfacecolor=c, markeredgecolor="black",
                                  markersize=5, label=text))
        if sweep is not None:
            handles.append(Line2D([], [], ls="", marker=".", color="#9a9a9a", label="brute-force sweep"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        ax.set_title(f"gear pair {pair}", loc="left")
        return finish(fig, target)


def _draw_events(ax, b, param, pair, quantity, labels, seen_kinds):
    n = b.sizes.get("event", 0)
    if n == 0:
        return
    p_pts = b[param].values
    y_pts = _values(b, quantity, pair)
    s_pts = b["arclength"].values
    for k in range(n):
        kind = str(b["event_kind"].values[k])
        if kind not in EVENT_MARKERS:
            continue
        # the event's ordinate: interpolated along the branch in arclength
        s = float(b["event_arclength"].values[k])
        if quantity == "section":
            y = float(b["event_state"].sel(state=f"x{pair}").values[k])
        else:
            y = float(np.interp(s, s_pts, y_pts))
        p = float(b["event_value"].values[k])
        m, c, _ = EVENT_MARKERS[kind]
        ax.plot([p], [y], ls="", marker=m, markerfacecolor=c, markeredgecolor="black", markersize=5.5,
                markeredgewidth=0.7, zorder=5)
        if kind not in seen_kinds:
            seen_kinds.append(kind)
        if labels:
            surface = str(b["event_surface"].values[k])
            text = f"{kind} {p:.5g}" + (f"\n{surface}" if surface else "")
            ax.annotate(text, (p, y), xytext=(4, 4), textcoords="offset points", fontsize=6.5, zorder=6)
    del p_pts


def _draw_sweep(ax, sweep, param, pair, quantity):
    if not isinstance(sweep, xr.Dataset) or sweep.attrs.get("parameter") != param:
        raise GeardynInputError("sweep", type(sweep).__name__, f"must be a bifurcation Dataset over {param!r}")
    sub = sweep.sel(pair=pair)
    for d in (sub["direction"].values if "direction" in sub.dims else [None]):
        s = sub.sel(direction=d) if d is not None else sub
        p = s[param].values
        if quantity == "kv_max":
            ax.plot(p, s["kv_max"].values, ls="", marker=".", markersize=2.5, color="#9a9a9a", zorder=1)
            continue
        x = s["poincare_x"].transpose(param, "sample").values
        pp = np.repeat(p[:, None], x.shape[1], axis=1)
        ok = np.isfinite(x)
        ax.plot(pp[ok], x[ok], ls="", marker=".", markersize=1.5, color="#9a9a9a", zorder=1, rasterized=True)


# -------------------------------------------------------------- boundary curves
def draw_boundary_curves(ax, curves: Sequence[xr.Dataset], x_parameter: str, y_parameter: str,
                         label: bool = True) -> None:
    """Draw `bifurcation_curve` results on an axes whose axes are the two parameters.

    Parameters
    ----------
    ax : matplotlib Axes
        Axes with the first parameter on x and the second on y (or the other way round).
    curves : sequence of xarray.Dataset
        `bifurcation_curve` results.
    x_parameter, y_parameter : str
        The parameters on the axes' x and y.
    label : bool
        Give each curve a legend label (its event kind, and surface for a grazing).

    Returns
    -------
    None

    Raises
    ------
    GeardynInputError
        For a dataset that is not a bifurcation_curve result or not in these parameters.

    Examples
    --------
    >>> import geardyn
    >>> pair = geardyn.load("single-pair").with_params(eps_n2=0.0)
    >>> branch = geardyn.continuation(pair, "omega", 0.6, 0.72, events=("grazing",))
    >>> curve = geardyn.bifurcation_curve(pair, branch, 0, ("omega", "e_m2"), [0.1, 0.11])
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().add_subplot()
    >>> draw_boundary_curves(ax, [curve], "omega", "e_m2")
    >>> len(ax.get_lines())
    2
    """
    for c in curves:
        if not isinstance(c, xr.Dataset) or c.attrs.get("kind") != "bifurcation_curve":
            raise GeardynInputError("curves", type(c).__name__, "must be bifurcation_curve results")
        if x_parameter not in c or y_parameter not in c:
            raise GeardynInputError("curves", c.attrs.get("parameters"),
                                    f"must be curves in ({x_parameter}, {y_parameter})")
        kind = str(c.attrs["event_kind"])
        m, col, _ = EVENT_MARKERS.get(kind, ("o", "#000000", kind))
        ok = c["found"].values
        text = kind + (f" {c.attrs['event_surface']}" if kind == "grazing" else "")
        ax.plot(c[x_parameter].values[ok], c[y_parameter].values[ok], color="white", lw=2.4, zorder=6)
        ax.plot(c[x_parameter].values[ok], c[y_parameter].values[ok], color="black" if kind != "grazing" else col,
                lw=1.2, ls="-" if kind != "PD" else (0, (3, 1.5)), zorder=7, label=text if label else None)


def motion_map_with_curves(pm: xr.Dataset, curves: Sequence[xr.Dataset], pair: Any = "12", path: Any = None,
                           **kwargs) -> Figure:
    """`plots.motion_map` with boundary curves (`bifurcation_curve` results) drawn over it.

    Parameters
    ----------
    pm : xarray.Dataset
        A `parameter_map` result in the curves' two parameters.
    curves : sequence of xarray.Dataset
        `bifurcation_curve` results.
    pair : str
        Mesh label.
    path : str or Path, optional
        Save the figure there (.png, .svg or .pdf).
    **kwargs
        Passed to `plots.motion_map`.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        As `plots.motion_map` and `draw_boundary_curves`.

    Examples
    --------
    >>> import geardyn
    >>> pair = geardyn.load("single-pair").with_params(eps_n2=0.0)
    >>> branch = geardyn.continuation(pair, "omega", 0.6, 0.72, events=("grazing",))
    >>> curve = geardyn.bifurcation_curve(pair, branch, 0, ("omega", "e_m2"), [0.1, 0.11])
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(pair, options=opts, omega=[0.68, 0.72], e_m2=[0.1, 0.11])
    >>> fig = motion_map_with_curves(pm, [curve], pair="12")
    >>> fig.axes[0].get_ylabel()
    'e_m2'
    """
    from geardyn.plots.maps import map_axes, motion_map

    target = check_path(path)
    xp, yp = map_axes(pm)
    with style():
        fig = motion_map(pm, pair=pair, **kwargs)
        ax = fig.axes[0]
        xl, yl = ax.get_xlim(), ax.get_ylim()
        draw_boundary_curves(ax, curves, xp, yp)
        ax.set_xlim(xl)
        ax.set_ylim(yl)
        return finish(fig, target)
