"""Basins of attraction and basin fractions (datasets of geardyn.analysis.basins).

Colours follow the paper's impact states of the chosen mesh: I = 0 red, I = 1 black,
I = 2 blue, irregular motion grey; attractors of the same family get different shades
of it, so every attractor has its own colour. Start states that diverged are pale yellow.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from matplotlib.colors import BoundaryNorm, ListedColormap, to_hex, to_rgb
from matplotlib.patches import Patch

from geardyn.errors import GeardynInputError
from geardyn.plots._common import (COLUMN_WIDTH, FAILED_COLOR, IMPACT_COLORS, IRREGULAR_COLOR, check_path, finish,
                                   new_figure, param_label, style, tag_axes)

#: how far each further shade of a family is mixed towards white (black: towards mid grey)
_SHADE_STEPS = (0.0, 0.45, 0.7, 0.25, 0.58, 0.82)


def _mix(color: str, towards: str, t: float) -> str:
    a, b = np.array(to_rgb(color)), np.array(to_rgb(towards))
    return to_hex((1 - t) * a + t * b)


def family_shade(impact: int | None, k: int) -> str:
    """The k-th shade of an impact-state family (None: the irregular greys).

    Parameters
    ----------
    impact : int or None
        Impact state I (0 red, 1 black, 2 blue), or None for irregular motion.
    k : int
        Index of the shade within the family (cycles).

    Returns
    -------
    str
        A hex colour.

    Raises
    ------
    KeyError
        For an impact state other than 0, 1, 2 or None.

    Examples
    --------
    >>> family_shade(0, 0) == family_shade(0, 0), family_shade(0, 0) != family_shade(0, 1)
    (True, True)
    """
    t = _SHADE_STEPS[k % len(_SHADE_STEPS)]
    if impact is None:               # greys lighter than the I = 1 family
        return _mix(IRREGULAR_COLOR, "#ffffff", 0.6 * t) if k % 2 == 0 else _mix(IRREGULAR_COLOR, "#8f8f8f", 0.5 * t)
    base = IMPACT_COLORS[int(impact)]
    if int(impact) == 1:             # black family stays darker than the irregular grey
        return _mix(base, "#707070", t)
    return _mix(base, "#ffffff", t) if k % 2 == 0 else _mix(base, "#000000", 0.6 * t)


def _pair_index(ds, pair) -> int:
    pairs = [str(p) for p in np.atleast_1d(ds["pair"].values)]
    if pair is None:
        return 0
    if str(pair) not in pairs:
        raise GeardynInputError("pair", pair, f"must be one of {pairs}")
    return pairs.index(str(pair))


def attractor_colors(ds, pair=None) -> list[str]:
    """One colour per attractor of a census: its impact-state family on `pair`, one shade each.

    Parameters
    ----------
    ds : xarray.Dataset
        An :func:`geardyn.attractors` or :func:`geardyn.basins` result.
    pair : str, optional
        Mesh label (default: the first mesh).

    Returns
    -------
    list of str
        Hex colours, in the order of the ``attractor`` dimension.

    Raises
    ------
    GeardynInputError
        For an unknown pair.

    Examples
    --------
    >>> import geardyn
    >>> census = geardyn.attractors(geardyn.load("single-pair"), 0.75, samples=8, confirm=0)
    >>> len(attractor_colors(census)) == census.sizes["attractor"]
    True
    """
    j = _pair_index(ds, pair)
    used: dict[Any, int] = {}
    colors = []
    for a in range(ds.sizes["attractor"]):
        impact = None if bool(ds["irregular"].values[a]) else int(ds["impact_state"].values[a, j])
        k = used.get(impact, 0)
        used[impact] = k + 1
        colors.append(family_shade(impact, k))
    return colors


def _label(ds, a: int, j: int) -> str:
    motion = str(ds["motion"].values[a, j])
    return f"{motion}  ({100 * float(ds['fraction'].values[a]):.1f} %)"


def basin_image(ds, path=None, *, pair=None, ax=None, show_points: bool = True):
    """Basin image of a :func:`geardyn.analysis.basins.basins` dataset.

    Every grid point is coloured by the attractor its start state reached; the legend
    names each attractor by its motion on `pair` (default the first mesh) with its basin
    fraction. When the grid axes are x and x' of that mesh, the attractors' sigma_n points
    are drawn on top.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.basins` result.
    path : str or Path, optional
        Save the figure there (.png, .svg or .pdf).
    pair : str, optional
        Mesh whose motion names the attractors.
    ax : matplotlib Axes, optional
        Draw into it instead of a new figure.
    show_points : bool
        Draw the attractors' sigma_n points.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        For a dataset without a basin image, an unknown pair or an unsupported suffix.

    Examples
    --------
    >>> import geardyn
    >>> image = geardyn.basins(geardyn.load("single-pair"), 0.75, x=("x12", -1, 3, 4), y=("v12", -2, 2, 3),
    ...                        confirm=0)
    >>> basin_image(image).axes[0].get_xlabel()
    '$x_{12}$'
    """
    target = check_path(path)
    if "basin_image" not in ds:
        raise GeardynInputError("dataset", sorted(ds.data_vars)[:8], "must be a basin image (geardyn.basins)")
    j = _pair_index(ds, pair)
    pair_name = str(np.atleast_1d(ds["pair"].values)[j])
    colors = attractor_colors(ds, pair)
    A = len(colors)
    cmap = ListedColormap([FAILED_COLOR] + colors)
    norm = BoundaryNorm(np.arange(-1.5, A + 0.5), cmap.N)
    xs, ys = ds["grid_x"].values, ds["grid_y"].values
    xname, yname = ds.attrs.get("x_coordinate", "x"), ds.attrs.get("y_coordinate", "y")
    with style():
        fig = None
        if ax is None:
            fig = new_figure(COLUMN_WIDTH + 1.4, COLUMN_WIDTH)
            ax = fig.add_subplot()
        ax.pcolormesh(_edges(xs), _edges(ys), ds["basin_image"].values, cmap=cmap, norm=norm, rasterized=True)
        ax.set_xlabel(_state_label(xname))
        ax.set_ylabel(_state_label(yname))
        tag_axes(ax, x=_length_role(xname), y=_length_role(yname))     # for engineering_axes
        ax.set_title(rf"basins at $\omega$ = {float(ds.attrs['omega']):.6g}, mesh {pair_name}")
        if show_points and {xname, yname} == {f"x{pair_name}", f"dx{pair_name}/dtau"}:
            for a in range(A):
                px, pv = ds["poincare_x"].values[a, j], ds["poincare_v"].values[a, j]
                pts = (px, pv) if xname.startswith("x") else (pv, px)
                ax.plot(*pts, ls="", marker="*", ms=11, mfc=colors[a], mec="white", mew=0.8, zorder=3)
        handles = [Patch(color=c, label=_label(ds, a, j)) for a, c in enumerate(colors)]
        if show_points and {xname, yname} == {f"x{pair_name}", f"dx{pair_name}/dtau"}:
            handles.append(_star("$\\sigma_n$ points of the attractors"))
        if int(ds["failed_count"].values):
            handles.append(Patch(color=FAILED_COLOR, label=f"diverged ({100 * float(ds['failed_fraction']):.1f} %)"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="attractor")
        if fig is None:
            return ax.figure
        return finish(fig, target)


def _length_role(name: str) -> str | None:
    """"displacement" for a position coordinate (x12, x1, y2: lengths in units of b_c), else None."""
    import re

    return "displacement" if re.fullmatch(r"[xy]\d+", str(name)) else None


def _state_label(name: str) -> str:
    if name.startswith("d") and name.endswith("/dtau"):
        return rf"$\dot x_{{{name[2:-5]}}}$" if name[1] == "x" else rf"$\dot{{{name[1]}}}_{{{name[2:-5]}}}$"
    if len(name) > 1 and name[0] in "xy":
        return rf"${name[0]}_{{{name[1:]}}}$"
    return name


def _edges(c: np.ndarray) -> np.ndarray:
    c = np.asarray(c, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def branch_colors(ds, pair=None) -> list[str]:
    """One colour per branch of a basin_fractions dataset: the impact family of its most
    frequent motion on `pair`, one shade per branch.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.basin_fractions` result.
    pair : str, optional
        Mesh label (default: the first mesh).

    Returns
    -------
    list of str
        Hex colours, in the order of the ``branch`` dimension.

    Raises
    ------
    GeardynInputError
        For an unknown pair.

    Examples
    --------
    >>> import geardyn
    >>> fr = geardyn.basin_fractions(geardyn.load("single-pair"), "omega", [0.7, 0.75], samples=8, sweep=False,
    ...                              confirm=0)
    >>> len(branch_colors(fr)) == fr.sizes["branch"]
    True
    """
    j = _pair_index(ds, pair)
    used: dict[Any, int] = {}
    colors = []
    for g in range(ds.sizes["branch"]):
        present = ds["present"].values[:, g]
        irregular = ds["irregular"].values[present, g]
        impacts = ds["impact_state"].values[present, g, j]
        if irregular.mean() > 0.5 or impacts.size == 0:
            impact = None
        else:
            values, counts = np.unique(impacts[~irregular], return_counts=True)
            impact = int(values[np.argmax(counts)])
        k = used.get(impact, 0)
        used[impact] = k + 1
        colors.append(family_shade(impact, k))
    return colors


def branch_events(branches) -> tuple[list[float], list[float]]:
    """(fold values, grazing values) of one or several continuation datasets.

    Parameters
    ----------
    branches : xarray.Dataset, sequence of them, or None
        :func:`geardyn.continuation` results: their ``SN`` events are folds, their
        ``grazing`` events grazings.

    Returns
    -------
    (list of float, list of float)
        The fold and the grazing values, each sorted.

    Raises
    ------
    GeardynInputError
        For a dataset without an events table.

    Examples
    --------
    >>> import geardyn
    >>> branch = geardyn.continuation(geardyn.load("single-pair"), "omega", 0.58, 0.8, step=0.02)
    >>> folds, grazings = branch_events(branch)
    >>> [round(v, 4) for v in folds], [round(v, 4) for v in grazings]
    ([0.6177, 0.7557], [0.7411])
    """
    if branches is None:
        return [], []
    if hasattr(branches, "data_vars"):
        branches = [branches]
    folds, grazings = [], []
    for b in branches:
        if "event_kind" not in b or "event_value" not in b:
            raise GeardynInputError("branches", sorted(b.data_vars)[:8], "must be continuation results "
                                    "(event_kind, event_value)")
        for kind, value in zip(b["event_kind"].values, b["event_value"].values):
            if str(kind) == "SN":
                folds.append(float(value))
            elif str(kind) == "grazing":
                grazings.append(float(value))
    return sorted(folds), sorted(grazings)


def basin_fraction_plot(ds, path=None, *, pair=None, folds: Sequence[float] = (), grazings: Sequence[float] = (),
                        branches=None, ax=None):
    """Stacked basin fractions along the parameter of a :func:`basin_fractions` dataset.

    Bands are branches (attractors matched from one value to the next), labelled with
    their motions on `pair`; the confidence interval of each band's fraction is drawn as
    an error bar at the band's top. The up/down sweep's coexistence interval(s) of that
    mesh are hatched, and fold / grazing points are marked when given: as values, or as
    the SN and grazing events of continuation datasets (`branches`, from
    :func:`geardyn.continuation`) inside the plotted range.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.basin_fractions` result.
    path : str or Path, optional
        Save the figure there (.png, .svg or .pdf).
    pair : str, optional
        Mesh label (default: the first mesh).
    folds, grazings : sequence of float
        Parameter values to mark.
    branches : xarray.Dataset or sequence, optional
        Continuation results whose SN and grazing events are marked.
    ax : matplotlib Axes, optional
        Draw into it.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        For an unknown pair, branches without events or an unsupported suffix.

    Examples
    --------
    >>> import geardyn
    >>> fr = geardyn.basin_fractions(geardyn.load("single-pair"), "omega", [0.7, 0.75], samples=8, sweep=False,
    ...                              confirm=0)
    >>> "omega" in basin_fraction_plot(fr, folds=[0.72]).axes[0].get_xlabel()
    True
    """
    target = check_path(path)
    extra_folds, extra_grazings = branch_events(branches)
    if ds.attrs.get("kind") != "basin_fractions":
        raise GeardynInputError("dataset", ds.attrs.get("kind"), "must come from basin_fractions")
    parameter = ds.attrs["parameter"]
    j = _pair_index(ds, pair)
    pair_name = str(np.atleast_1d(ds["pair"].values)[j])
    vals = ds[parameter].values
    frac = ds["fraction"].values
    colors = branch_colors(ds, pair)
    lo, hi = float(vals.min()), float(vals.max())
    folds = [v for v in list(folds) + extra_folds if lo <= v <= hi]
    grazings = [v for v in list(grazings) + extra_grazings if lo <= v <= hi]
    with style():
        fig = None
        if ax is None:
            fig = new_figure(COLUMN_WIDTH + 1.6, COLUMN_WIDTH * 0.85)
            ax = fig.add_subplot()
        ax.stackplot(vals, frac.T, colors=colors, linewidth=0.3, edgecolor="white")
        top = np.cumsum(frac, axis=1)
        half = 0.5 * (ds["fraction_high"].values - ds["fraction_low"].values)
        for g in range(frac.shape[1]):
            present = ds["present"].values[:, g]
            ax.errorbar(vals[present], top[present, g], yerr=half[present, g], ls="", ecolor="0.3", elinewidth=0.6,
                        capsize=1.5, zorder=3)
        failed = ds["failed_fraction"].values
        if np.any(failed > 0):
            ax.fill_between(vals, top[:, -1] if frac.shape[1] else 0, top[:, -1] + failed if frac.shape[1] else failed,
                            color=FAILED_COLOR, lw=0)
        handles = []
        for g, c in enumerate(colors):
            motions = [str(m) for m in ds["motion"].values[:, g, j] if str(m)]
            names = list(dict.fromkeys(motions))
            text = ", ".join(names[:3]) + (" ..." if len(names) > 3 else "")
            handles.append(Patch(color=c, label=f"branch {g}: {text}"))
        if "coexistence_start" in ds:
            for start, end, p in zip(ds["coexistence_start"].values, ds["coexistence_end"].values,
                                     ds["coexistence_pair"].values):
                if str(p) != pair_name:
                    continue
                ax.axvspan(float(start), float(end), facecolor="none", edgecolor="0.55", hatch="////", lw=0.0,
                           alpha=0.6, zorder=2)
            handles.append(Patch(facecolor="none", edgecolor="0.55", hatch="////", label="up/down sweeps differ"))
        for value in folds:
            ax.axvline(float(value), color="0.1", ls="--", lw=0.9, zorder=4)
        if len(folds):
            handles.append(_line("--", "fold"))
        for value in grazings:
            ax.axvline(float(value), color="0.1", ls=":", lw=1.1, zorder=4)
        if len(grazings):
            handles.append(_line(":", "grazing"))
        ax.set_xlim(float(vals.min()), float(vals.max()))
        ax.set_ylim(0, 1)
        ax.set_xlabel(param_label(ds, parameter))
        ax.set_ylabel("basin fraction")
        tag_axes(ax, x=parameter)                 # for engineering_axes (rpm, um)
        ax.set_title(f"basin fractions, mesh {pair_name} ({int(ds.attrs['samples'])} start states per value)")
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        if fig is None:
            return ax.figure
        return finish(fig, target)


def _line(ls: str, label: str):
    from matplotlib.lines import Line2D

    return Line2D([], [], color="0.1", ls=ls, lw=1.0, label=label)


def census_plot(ds, path=None, *, pair=None, ax=None):
    """Start states of a random census projected on (x, x') of `pair`, coloured by the
    attractor they reached, with each attractor's sigma_n points on top.

    Parameters
    ----------
    ds : xarray.Dataset
        An :func:`geardyn.attractors` result.
    path : str or Path, optional
        Save the figure there (.png, .svg or .pdf).
    pair : str, optional
        Mesh label (default: the first mesh).
    ax : matplotlib Axes, optional
        Draw into it.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        For an unknown pair or an unsupported suffix.

    Examples
    --------
    >>> import geardyn
    >>> census = geardyn.attractors(geardyn.load("single-pair"), 0.75, samples=8, confirm=0)
    >>> census_plot(census).axes[0].get_xlabel()
    '$x_{12}$ at start'
    """
    target = check_path(path)
    if "basin" not in ds or "attractor" not in ds.dims:
        raise GeardynInputError("dataset", sorted(ds.data_vars)[:8], "must be a census (geardyn.attractors)")
    j = _pair_index(ds, pair)
    pair_name = str(np.atleast_1d(ds["pair"].values)[j])
    names = [str(s) for s in ds["state"].values]
    xname, vname = f"x{pair_name}", f"dx{pair_name}/dtau"
    if xname not in names or vname not in names:
        raise GeardynInputError("pair", pair_name, f"the state has no coordinates {xname}, {vname} (full form?)")
    xs = ds["start_state"].values[:, names.index(xname)]
    vs = ds["start_state"].values[:, names.index(vname)]
    colors = attractor_colors(ds, pair)
    basin = ds["basin"].values
    with style():
        fig = None
        if ax is None:
            fig = new_figure(COLUMN_WIDTH + 1.4, COLUMN_WIDTH)
            ax = fig.add_subplot()
        palette = np.array([FAILED_COLOR] + colors, dtype=object)
        size = float(np.clip(4000.0 / max(len(xs), 1), 0.5, 12.0))
        ax.scatter(xs, vs, c=list(palette[basin + 1]), s=size, linewidths=0, rasterized=True)
        for a, c in enumerate(colors):
            ax.plot(ds["poincare_x"].values[a, j], ds["poincare_v"].values[a, j], ls="", marker="*", ms=11, mfc=c,
                    mec="0.2", mew=0.7, zorder=3)
        handles = [Patch(color=c, label=_label(ds, a, j)) for a, c in enumerate(colors)]
        handles.append(_star("$\\sigma_n$ points of the attractors"))
        if int(ds["failed_count"].values):
            handles.append(Patch(color=FAILED_COLOR, label=f"diverged ({100 * float(ds['failed_fraction']):.1f} %)"))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="attractor")
        ax.set_xlabel(_state_label(xname) + " at start")
        ax.set_ylabel(_state_label(vname) + " at start")
        tag_axes(ax, x="displacement")
        ax.set_title(rf"census at $\omega$ = {float(ds.attrs['omega']):.6g}: {int(ds.attrs['samples'])} start states")
        if fig is None:
            return ax.figure
        return finish(fig, target)


def _star(label: str):
    from matplotlib.lines import Line2D

    return Line2D([], [], ls="", marker="*", ms=9, mfc="0.6", mec="0.2", mew=0.7, label=label)
