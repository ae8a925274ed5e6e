"""Single trajectories: phase diagrams with Poincare sections (Fig. 4, Fig. 8a) and time
responses of x and K_v (Fig. 8)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from geardyn.errors import GeardynInputError
from geardyn.plots._common import (
    FULL_WIDTH,
    as_label,
    check_path,
    finish,
    fmt_number,
    mark_backlash,
    new_figure,
    panel_letter,
    require_vars,
    select_pair,
    style,
    tag_axes,
    v_label,
    x_label,
)

__all__ = ["phase_diagram", "phase_grid", "time_response"]

TRAJECTORY_COLOR = "#202020"
SECTION_STYLE = {
    "n": dict(marker="o", s=16, c="#d62728", edgecolors="none", zorder=5,
              label=r"$\sigma_n$"),
    "p": dict(marker="^", s=22, facecolors="none", edgecolors="#0072b2", linewidths=0.9,
              zorder=4, label=r"$\sigma_p$ (drive flank)"),
    "q": dict(marker="v", s=22, facecolors="none", edgecolors="#009e73", linewidths=0.9,
              zorder=4, label=r"$\sigma_q$ (back flank)"),
}


def _section_handles() -> list[Line2D]:
    out = []
    for key in ("n", "p", "q"):
        st = SECTION_STYLE[key]
        filled = key == "n"
        colour = st["c"] if filled else st["edgecolors"]
        out.append(Line2D([], [], ls="", marker=st["marker"], markersize=5,
                          markerfacecolor=colour if filled else "none",
                          markeredgecolor=colour, markeredgewidth=0 if filled else 0.9,
                          label=st["label"]))
    out.insert(0, Line2D([], [], color=TRAJECTORY_COLOR, lw=0.7, label="trajectory"))
    return out


def _window(sub: Any, omega: float | None, periods: float | None) -> np.ndarray:
    tau = np.asarray(sub["tau"].values, dtype=float)
    keep = np.ones(tau.shape, dtype=bool)
    if periods is not None and omega and tau.size:
        start = tau[-1] - float(periods) * 2.0 * math.pi / float(omega)
        keep = tau >= start - 1e-12
    return keep


def _crossings(sub: Any, b: float, tau_min: float | None = None) -> dict[str, np.ndarray]:
    """Drive-flank (sigma_p) and back-flank (sigma_q) crossings as (tau, x, v) arrays."""
    empty = np.zeros((0, 3))
    if "crossing_flank" not in sub or "crossing_v" not in sub:
        return {"p": empty, "q": empty}
    flank = np.asarray(sub["crossing_flank"].values, dtype=float).ravel()
    v = np.asarray(sub["crossing_v"].values, dtype=float).ravel()
    tau = (np.asarray(sub["crossing_tau"].values, dtype=float).ravel()
           if "crossing_tau" in sub else np.full(flank.shape, np.nan))
    surface = (np.asarray(sub["crossing_surface"].values, dtype=float).ravel()
               if "crossing_surface" in sub else np.full(flank.shape, np.nan))
    x = surface * b
    ok = np.isfinite(flank) & np.isfinite(v) & np.isfinite(x)
    if tau_min is not None:
        ok &= ~(np.isfinite(tau) & (tau < tau_min))
    out = {}
    for key, sign in (("p", 1.0), ("q", -1.0)):
        m = ok & (flank == sign)
        out[key] = np.column_stack([tau[m], x[m], v[m]])
    return out


def _motion_of(ds: Any, sub: Any) -> str:
    if "motion" in sub:
        return as_label(sub["motion"].values)
    return as_label(ds.attrs.get("motion", ""))


def _title(ds: Any, sub: Any, with_b: bool = False) -> str:
    parts = []
    if "omega" in ds.attrs:
        parts.append(rf"$\omega={fmt_number(ds.attrs['omega'])}$")
    if with_b and "backlash" in sub:
        parts.append(rf"$b={fmt_number(float(sub['backlash'].values))}$")
    motion = _motion_of(ds, sub)
    if motion:
        parts.append(motion if motion[0].isdigit() else f"{motion} motion")
    return ", ".join(parts)


def _draw_phase(ax: Any, ds: Any, sub: Any, pair: str, periods: float | None) -> None:
    omega = ds.attrs.get("omega")
    b = float(sub["backlash"].values) if "backlash" in sub else float("nan")
    keep = _window(sub, omega, periods)
    x = np.asarray(sub["x"].values, dtype=float)[keep]
    v = np.asarray(sub["v"].values, dtype=float)[keep]
    ax.plot(x, v, color=TRAJECTORY_COLOR, lw=0.6, zorder=2, rasterized=x.size > 50_000,
            solid_joinstyle="round")
    if "poincare_x" in sub and "poincare_v" in sub:
        px = np.asarray(sub["poincare_x"].values, dtype=float).ravel()
        pv = np.asarray(sub["poincare_v"].values, dtype=float).ravel()
        ok = np.isfinite(px) & np.isfinite(pv)
        ax.scatter(px[ok], pv[ok], **SECTION_STYLE["n"])
    tau = np.asarray(sub["tau"].values, dtype=float)[keep]
    cross = _crossings(sub, b, float(tau[0]) if periods is not None and tau.size else None)
    for key in ("p", "q"):
        pts = cross[key]
        if len(pts):
            ax.scatter(pts[:, 1], pts[:, 2], **SECTION_STYLE[key])
    ax.set_xlabel(x_label(pair))
    ax.set_ylabel(v_label(pair))
    ax.axhline(0.0, color="0.75", lw=0.5, zorder=1)
    mark_backlash(ax, b, axis="x")


def phase_diagram(ds: Any, pair: Any = "12", ax: Any = None, path: Any = None, *,
                  title: str | None = None, legend: bool = True,
                  periods: float | None = None) -> Figure:
    """Phase diagram x vs dx/dtau with the Poincare sections superposed (one panel of
    paper Fig. 4; Fig. 8a): trajectory as a thin line, sigma_n points as red dots,
    sigma_p (drive-flank crossings, at the drive surface) and sigma_q (back flank) as
    open triangles, dashed lines at x = +-b, title with omega and the motion code.

    ``ax`` draws into an existing axes (its figure is returned); ``periods`` keeps only
    the last so many forcing periods 2*pi/omega of the trajectory.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``geardyn.simulate``.
    pair : str
        The mesh.
    ax : matplotlib Axes, optional
        Draw into it (its figure is returned).
    path : path, optional
        Where to save the figure.
    title, legend, periods
        Title (default: omega and motion), legend, last periods kept.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (saved to `path` when given: PNG at 200 dpi, SVG or PDF).

    Raises
    ------
    GeardynInputError
        A variable the figure needs is missing, an unknown mesh or direction, or a
        path whose suffix is not .png, .svg or .pdf.

    Examples
    --------
    >>> import geardyn
    >>> run = geardyn.simulate(geardyn.load("single-pair"), 0.75, transient=20, periods=4)
    >>> from geardyn.plots import phase_diagram
    >>> len(phase_diagram(run, pair="12").axes)
    1
    """
    target = check_path(path)
    require_vars(ds, ["x", "v"], "ds")
    label = as_label(pair)
    sub = select_pair(ds, label)
    with style():
        own = ax is None
        if own:
            fig = new_figure(4.6, 3.0)
            ax = fig.add_subplot()
        else:
            fig = ax.get_figure()
        _draw_phase(ax, ds, sub, label, periods)
        ax.set_title(_title(ds, sub) if title is None else title, loc="left")
        if legend:
            where = (dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
                     if own else dict(loc="best"))
            ax.legend(handles=_section_handles(), fontsize=7, handlelength=1.4, **where)
        return finish(fig, target)


def phase_grid(list_of_ds: Sequence[Any], pair: Any = "12", ncols: int = 3, path: Any = None,
               *, panel_size: tuple[float, float] = (2.4, 2.2),
               periods: float | None = None) -> Figure:
    """Grid of phase diagrams with Poincare sections, panels lettered (a), (b), ...
    (paper Fig. 4, nine panels). One shared legend below the grid.

    Parameters
    ----------
    list_of_ds : sequence of xarray.Dataset
        Results of ``geardyn.simulate``, one per panel.
    pair : str
        The mesh.
    ncols : int
        Panels per row.
    path : path, optional
        Where to save the figure.
    panel_size, periods
        Size of a panel; last periods kept.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (saved to `path` when given: PNG at 200 dpi, SVG or PDF).

    Raises
    ------
    GeardynInputError
        A variable the figure needs is missing, an unknown mesh or direction, or a
        path whose suffix is not .png, .svg or .pdf.

    Examples
    --------
    >>> import geardyn
    >>> run = geardyn.simulate(geardyn.load("single-pair"), 0.75, transient=20, periods=4)
    >>> from geardyn.plots import phase_grid
    >>> len(phase_grid([run, run], ncols=2).axes)
    2
    """
    target = check_path(path)
    items = list(list_of_ds)
    if not items:
        raise GeardynInputError("list_of_ds", items, "must contain at least one dataset")
    if int(ncols) < 1:
        raise GeardynInputError("ncols", ncols, "must be >= 1")
    ncols = min(int(ncols), len(items))
    nrows = math.ceil(len(items) / ncols)
    label = as_label(pair)
    for ds in items:
        require_vars(ds, ["x", "v"], "list_of_ds[i]")
    with style():
        fig = new_figure(panel_size[0] * ncols + 0.2, panel_size[1] * nrows + 0.4)
        for k, ds in enumerate(items):
            ax = fig.add_subplot(nrows, ncols, k + 1)
            sub = select_pair(ds, label)
            _draw_phase(ax, ds, sub, label, periods)
            ax.set_title(f"{panel_letter(k)} {_title(ds, sub)}", loc="left", fontsize=8.5)
        fig.legend(handles=_section_handles(), loc="outside lower center", ncols=4)
        return finish(fig, target)


def time_response(ds: Any, pair: Any = "12", path: Any = None, *,
                  periods: float | None = None, width: float = FULL_WIDTH,
                  height: float = 3.6) -> Figure:
    """Response of one mesh (paper Fig. 8): (a) phase diagram with Poincare sections,
    (b) x(tau) with the +-b lines and the flank crossings, (c) K_v(tau) with the zero
    line. ``periods`` keeps the last so many forcing periods for all three panels.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of ``geardyn.simulate``.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    periods, width, height
        Last periods kept; figure size.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (saved to `path` when given: PNG at 200 dpi, SVG or PDF).

    Raises
    ------
    GeardynInputError
        A variable the figure needs is missing, an unknown mesh or direction, or a
        path whose suffix is not .png, .svg or .pdf.

    Examples
    --------
    >>> import geardyn
    >>> run = geardyn.simulate(geardyn.load("single-pair"), 0.75, transient=20, periods=4)
    >>> from geardyn.plots import time_response
    >>> len(time_response(run, pair="12").axes)        # phase, x(tau), K_v(tau)
    3
    """
    target = check_path(path)
    require_vars(ds, ["x", "v", "kv"], "ds")
    label = as_label(pair)
    sub = select_pair(ds, label)
    omega = ds.attrs.get("omega")
    b = float(sub["backlash"].values) if "backlash" in sub else float("nan")
    with style():
        fig = new_figure(width, height)
        gs = fig.add_gridspec(2, 2, width_ratios=[1.0, 1.45])
        ax_phase = fig.add_subplot(gs[:, 0])
        _draw_phase(ax_phase, ds, sub, label, periods)
        ax_phase.set_title("(a)", loc="left")

        keep = _window(sub, omega, periods)
        tau = np.asarray(sub["tau"].values, dtype=float)[keep]
        x = np.asarray(sub["x"].values, dtype=float)[keep]
        kv = np.asarray(sub["kv"].values, dtype=float)[keep]

        ax_x = fig.add_subplot(gs[0, 1])
        ax_x.plot(tau, x, color=TRAJECTORY_COLOR, lw=0.7, rasterized=tau.size > 50_000)
        cross = _crossings(sub, b, float(tau[0]) if tau.size else None)
        for key in ("p", "q"):
            pts = cross[key]
            pts = pts[np.isfinite(pts[:, 0])] if len(pts) else pts
            if len(pts):
                ax_x.scatter(pts[:, 0], pts[:, 1], **{**SECTION_STYLE[key], "s": 14})
        ax_x.set_ylabel(x_label(label))
        tag_axes(ax_x, x="tau", y="displacement")
        ax_x.set_title("(b)", loc="left")
        ax_x.tick_params(axis="x", labelbottom=False)
        if tau.size:
            ax_x.set_xlim(tau[0], tau[-1])
        mark_backlash(ax_x, b, axis="y")

        ax_k = fig.add_subplot(gs[1, 1], sharex=ax_x)
        ax_k.plot(tau, kv, color="#7a1f5c", lw=0.7, rasterized=tau.size > 50_000)
        ax_k.axhline(0.0, color="0.35", lw=0.6, ls="-", zorder=1)
        ax_k.set_ylabel(r"$K_v$")
        tag_axes(ax_k, x="tau", y="load")
        ax_k.set_xlabel(r"$\tau$")
        ax_k.set_title("(c)", loc="left")
        fig.suptitle(f"gear pair {label}: {_title(ds, sub, with_b=True)}")
        fig.legend(handles=_section_handles(), loc="outside lower center", ncols=4)
        return finish(fig, target)
