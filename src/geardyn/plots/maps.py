"""Two-parameter maps: motion domains (Fig. 5b-d), K_vmax map and surface (Fig. 6),
stacked bifurcation diagrams (Fig. 5a)."""

from __future__ import annotations

import math

from collections import deque
from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from geardyn import schema
from geardyn.errors import GeardynInputError
from geardyn.plots._common import (
    FAILED_COLOR,
    FULL_WIDTH,
    IMPACT_COLORS,
    IRREGULAR_COLOR,
    as_label,
    cell_edges,
    check_path,
    finish,
    impact_handles,
    labels_array,
    motion_classes,
    new_figure,
    param_label,
    point_size,
    require_vars,
    select_direction,
    select_pair,
    style,
    tag_axes,
    text_color_on,
    nti_color,
    x_label,
)

__all__ = ["motion_map", "kv_max_map", "kv_max_surface", "bifurcation_stack"]

_OTHER_DIMS = ("pair", "direction", "sample", "interval")
_IRREGULAR_KEY = "\x00irregular"
_LONG_KEY = "\x02long"
#: periodic motions with more forcing periods than this are drawn as one grey class (schema.LONG_PERIOD)
LONG_PERIOD = schema.LONG_PERIOD
LONG_PERIOD_COLOR = "#9c9c9c"


def map_axes(pm: Any, variable: str = "motion_nti") -> tuple[str, str]:
    """The (x, y) parameter names of a parameter map.

    Parameters
    ----------
    pm : xarray.Dataset
        A `parameter_map` result (or a slice of one).
    variable : str
        The variable whose dims name the axes when the attributes do not.

    Returns
    -------
    (str, str)
        The attributes ``x_parameter`` / ``y_parameter``, else the two remaining dims of
        `variable` in (y, x) order.

    Raises
    ------
    GeardynInputError
        When the axes cannot be told, or a named parameter is not a dimension.

    Examples
    --------
    >>> import geardyn
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.6, 0.8], b=[0.8, 1.0])
    >>> map_axes(pm)
    ('omega', 'b')
    """
    xp, yp = pm.attrs.get("x_parameter"), pm.attrs.get("y_parameter")
    if not (xp and yp):
        source = variable if variable in pm else next(iter(pm.data_vars))
        dims = [d for d in pm[source].dims if d not in _OTHER_DIMS]
        if len(dims) != 2:
            raise GeardynInputError("pm.attrs['x_parameter']", xp,
                                    "parameter map must name its two parameters")
        yp, xp = yp or dims[0], xp or dims[1]
    for name in (xp, yp):
        if name not in pm.dims:
            raise GeardynInputError("pm.attrs", name, "parameter must be a dimension of the map")
    return str(xp), str(yp)


def _grid(sub: Any, var: str, xp: str, yp: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values of ``var`` on the (y, x) plane with both axes sorted ascending."""
    xs = np.asarray(sub[xp].values, dtype=float)
    ys = np.asarray(sub[yp].values, dtype=float)
    ox, oy = np.argsort(xs, kind="stable"), np.argsort(ys, kind="stable")
    arr = sub[var].transpose(yp, xp, ...).values
    return xs[ox], ys[oy], arr[oy][:, ox]


def _prepare(pm: Any, pair: Any, direction: str | None) -> tuple[Any, str, str]:
    xp, yp = map_axes(pm)
    sub = select_pair(select_direction(pm, direction), as_label(pair))
    return sub, xp, yp


def _display_keys(sub: Any, xp: str, yp: str) -> tuple[np.ndarray, ...]:
    """(x, y, key(y, x), label(y, x), info): the display class of every cell, from the typed
    motion (schema): failed runs by status, motions without a period as one irregular key,
    periodic motions longer than LONG_PERIOD as one grey key, the others as ``nT-I``
    (info maps such a key to its (n, I))."""
    mc = motion_classes(sub)
    xs, ys, names = _grid(mc, "name", xp, yp)
    failed, periodic, period, impact = (_grid(mc, k, xp, yp)[2] for k in ("failed", "periodic", "period", "impact"))
    labels = labels_array(_grid(sub, "motion_nti", xp, yp)[2]) if "motion_nti" in sub else names
    keys = np.empty(names.shape, dtype=object)
    info: dict[str, tuple[int, int]] = {}
    for idx in np.ndindex(names.shape):
        if failed[idx]:
            keys[idx] = "\x01" + str(names[idx])
        elif not periodic[idx] or impact[idx] not in (0, 1, 2):
            keys[idx] = _IRREGULAR_KEY
        elif period[idx] > LONG_PERIOD:
            keys[idx] = _LONG_KEY     # the paper greys long-periodic motions with the irregular ones
        else:
            n, i = int(period[idx]), int(impact[idx])
            key = f"{n}T-{i}"             # rendered from the data at this edge
            info[key] = (n, i)
            keys[idx] = key
    return xs, ys, keys, labels, info


def _legend_entries(keys: np.ndarray, labels: np.ndarray, info: dict) -> list[tuple[str, str, str]]:
    """(key, legend text, colour), ordered by impact state, then n; irregular, failed last."""
    present = sorted(set(keys.ravel().tolist()))
    regular, failed, irregular = [], [], False
    long_period = False
    for key in present:
        if key == _LONG_KEY:
            long_period = True
        elif key == _IRREGULAR_KEY:
            irregular = True
        elif key.startswith("\x01"):
            failed.append(key)
        else:
            regular.append(key)
    regular.sort(key=lambda k: (info[k][1], info[k][0], k))
    out = [(k, k, nti_color(*info[k])) for k in regular]
    if long_period:
        out.append((_LONG_KEY, f"long period (n > {LONG_PERIOD})", LONG_PERIOD_COLOR))
    if irregular:
        raw = sorted({lab for lab, key in zip(labels.ravel(), keys.ravel())
                      if key == _IRREGULAR_KEY and lab and lab.lower() != "irregular"})
        text = "irregular" + (f" ({', '.join(raw)})" if raw else "")
        out.append((_IRREGULAR_KEY, text, IRREGULAR_COLOR))
    for key in failed:
        out.append((key, key[1:], FAILED_COLOR))
    return out


def _boundary_segments(codes: np.ndarray, xe: np.ndarray, ye: np.ndarray) -> list:
    """Cell edges across which the code changes, merged along rows/columns."""
    segs = []
    ny, nx = codes.shape
    # vertical edges between columns j and j+1
    diff = codes[:, 1:] != codes[:, :-1]
    for j in range(nx - 1):
        col = diff[:, j]
        i = 0
        while i < ny:
            if col[i]:
                k = i
                while k + 1 < ny and col[k + 1]:
                    k += 1
                segs.append([(xe[j + 1], ye[i]), (xe[j + 1], ye[k + 1])])
                i = k + 1
            else:
                i += 1
    diff = codes[1:, :] != codes[:-1, :]
    for i in range(ny - 1):
        row = diff[i]
        j = 0
        while j < nx:
            if row[j]:
                k = j
                while k + 1 < nx and row[k + 1]:
                    k += 1
                segs.append([(xe[j], ye[i + 1]), (xe[k + 1], ye[i + 1])])
                j = k + 1
            else:
                j += 1
    return segs


def _components(codes: np.ndarray) -> list[tuple[int, list[tuple[int, int]]]]:
    """4-connected regions of equal code: (code, cells)."""
    ny, nx = codes.shape
    seen = np.zeros(codes.shape, dtype=bool)
    out = []
    for i0 in range(ny):
        for j0 in range(nx):
            if seen[i0, j0]:
                continue
            code = codes[i0, j0]
            cells, queue = [], deque([(i0, j0)])
            seen[i0, j0] = True
            while queue:
                i, j = queue.popleft()
                cells.append((i, j))
                for a, c in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                    if 0 <= a < ny and 0 <= c < nx and not seen[a, c] and codes[a, c] == code:
                        seen[a, c] = True
                        queue.append((a, c))
            out.append((int(code), cells))
    return out


def _depth(codes: np.ndarray) -> np.ndarray:
    """Number of erosions a cell survives (distance to another code or the map edge)."""
    depth = np.zeros(codes.shape, dtype=int)
    alive = np.ones(codes.shape, dtype=bool)
    level = 0
    while alive.any():
        depth[alive] = level
        pad = np.pad(alive, 1, constant_values=False)
        same = np.pad(codes, 1, constant_values=-1)
        inner = same[1:-1, 1:-1]
        keep = alive.copy()
        for di, dj in ((0, 1), (2, 1), (1, 0), (1, 2)):
            keep &= pad[di:di + codes.shape[0], dj:dj + codes.shape[1]]
            keep &= same[di:di + codes.shape[0], dj:dj + codes.shape[1]] == inner
        alive = keep
        level += 1
    return depth


def _annotate_regions(fig: Figure, ax: Any, codes: np.ndarray, xs: np.ndarray, ys: np.ndarray,
                      xe: np.ndarray, ye: np.ndarray, entries: list, min_cells: int) -> None:
    """Write each label inside its larger regions, where it fits and does not collide."""
    depth = _depth(codes)
    texts = []
    for code, cells in sorted(_components(codes), key=lambda c: -len(c[1])):
        key, text, colour = entries[code]
        if key == _IRREGULAR_KEY or key.startswith("\x01") or len(cells) < min_cells:
            continue
        arr = np.array(cells)
        d = depth[arr[:, 0], arr[:, 1]]
        best = arr[d == d.max()]
        centre = arr.mean(axis=0)
        i, j = best[np.argmin(((best - centre) ** 2).sum(axis=1))]
        t = ax.text(xs[j], ys[i], text, ha="center", va="center", fontsize=6.5,
                    color=text_color_on(colour), zorder=4, clip_on=True)
        texts.append((t, code))
    if not texts:
        return
    fig.draw_without_rendering()
    inv = ax.transData.inverted()
    kept = []
    for t, code in texts:
        bb = t.get_window_extent()
        (x0, y0), (x1, y1) = inv.transform([(bb.x0 - 2, bb.y0 - 1), (bb.x1 + 2, bb.y1 + 1)])
        j0, j1 = np.searchsorted(xe, [x0, x1]) - 1
        i0, i1 = np.searchsorted(ye, [y0, y1]) - 1
        fits = (j0 >= 0 and i0 >= 0 and j1 < codes.shape[1] and i1 < codes.shape[0]
                and bool((codes[i0:i1 + 1, j0:j1 + 1] == code).all()))
        fits = fits and not any(bb.overlaps(o) for o in kept)
        t.set_visible(fits)
        if fits:
            kept.append(bb)


def motion_map(pm: Any, pair: Any = "12", path: Any = None, *, direction: str | None = "up",
               annotate: bool = True, width: float = FULL_WIDTH, height: float = 3.4,
               legend_cols: int = 1) -> Figure:
    """Distribution domains of the motions in the two-parameter plane (paper Fig. 5b-d).

    Categorical image of ``motion_nti``: a fixed colour per label (1T-0 red family, nT-1
    black/grey family, nT-2 blue family, shades by n), irregular motion (QP, chaos,
    irregular, period 0) light grey, failed runs (status other than "ok") pale yellow.
    Thin black lines mark where the label changes between neighbouring cells; large
    regions carry their label; the legend lists every label present.

    Parameters
    ----------
    pm : xarray.Dataset
        A result of ``geardyn.parameter_map``.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    direction, annotate, width, height, legend_cols
        Sweep direction; region labels; figure size; legend columns.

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
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.6, 0.8], b=[0.5, 1.0])
    >>> from geardyn.plots import motion_map
    >>> len(motion_map(pm, pair="12").axes)
    1
    """
    target = check_path(path)
    require_vars(pm, ["motion_nti"], "pm")
    sub, xp, yp = _prepare(pm, pair, direction)
    xs, ys, keys, labels, info = _display_keys(sub, xp, yp)
    entries = _legend_entries(keys, labels, info)
    index = {key: k for k, (key, _, _) in enumerate(entries)}
    codes = np.vectorize(index.__getitem__, otypes=[int])(keys) if keys.size else \
        np.zeros(keys.shape, dtype=int)
    xe, ye = cell_edges(xs), cell_edges(ys)
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        cmap = ListedColormap([c for _, _, c in entries] or [IRREGULAR_COLOR])
        norm = BoundaryNorm(np.arange(len(entries) + 1) - 0.5, cmap.N)
        ax.pcolormesh(xe, ye, codes, cmap=cmap, norm=norm, shading="flat",
                      rasterized=True, linewidth=0, antialiased=False)
        segs = _boundary_segments(codes, xe, ye)
        if segs:
            ax.add_collection(LineCollection(segs, colors="black", linewidths=0.5,
                                             capstyle="projecting", zorder=3))
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xlabel(param_label(pm, xp))
        ax.set_ylabel(param_label(pm, yp))
        tag_axes(ax, x=xp, y=yp)
        ax.set_title(f"gear pair {as_label(pair)}", loc="left")
        handles = [Patch(facecolor=c, edgecolor="black", linewidth=0.4, label=text)
                   for _, text, c in entries]
        cols = max(legend_cols, math.ceil(len(handles) / 14))
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, ncols=cols, title="motion", title_fontsize=8,
                  handlelength=1.2, handleheight=0.9)
        if annotate and codes.size:
            _annotate_regions(fig, ax, codes, xs, ys, xe, ye, entries,
                              min_cells=max(4, int(0.01 * codes.size)))
        return finish(fig, target)


def kv_max_map(pm: Any, pair: Any = "12", path: Any = None, *, direction: str | None = "up",
               boundaries: bool = True, cmap: str = "viridis", width: float = FULL_WIDTH * 0.8,
               height: float = 3.2) -> Figure:
    """Heat map of the maximum dynamic load coefficient K_vmax over the parameter plane,
    with a colour bar (paper Fig. 6, plan view). ``boundaries`` overlays the motion-domain
    boundaries of ``motion_nti`` (when present) as thin white lines.

    Parameters
    ----------
    pm : xarray.Dataset
        A result of ``geardyn.parameter_map``.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    direction, boundaries, cmap, width, height
        Sweep direction; motion-domain boundaries; colour map; figure size.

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
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.6, 0.8], b=[0.5, 1.0])
    >>> from geardyn.plots import kv_max_map
    >>> len(kv_max_map(pm, pair="12").axes)        # map and colour bar
    2
    """
    target = check_path(path)
    require_vars(pm, ["kv_max"], "pm")
    xp, yp = map_axes(pm, "kv_max")
    sub = select_pair(select_direction(pm, direction), as_label(pair))
    xs, ys, kv = _grid(sub, "kv_max", xp, yp)
    kv = np.ma.masked_invalid(kv.astype(float))
    xe, ye = cell_edges(xs), cell_edges(ys)
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        mesh = ax.pcolormesh(xe, ye, kv, cmap=cmap, shading="flat", rasterized=True)
        if boundaries and "motion_nti" in sub:
            _, _, keys, labels, info = _display_keys(sub, xp, yp)
            entries = _legend_entries(keys, labels, info)
            index = {key: k for k, (key, _, _) in enumerate(entries)}
            codes = np.vectorize(index.__getitem__, otypes=[int])(keys)
            segs = _boundary_segments(codes, xe, ye)
            if segs:
                ax.add_collection(LineCollection(segs, colors="white", linewidths=0.45,
                                                 alpha=0.8, zorder=3))
        ax.set_xlim(xe[0], xe[-1])
        ax.set_ylim(ye[0], ye[-1])
        ax.set_xlabel(param_label(pm, xp))
        ax.set_ylabel(param_label(pm, yp))
        tag_axes(ax, x=xp, y=yp)
        ax.set_title(f"gear pair {as_label(pair)}", loc="left")
        cbar = fig.colorbar(mesh, ax=ax, pad=0.02, fraction=0.05)
        cbar.set_label(r"$K_{v\max}$")
        tag_axes(cbar.ax, y="load")
        cbar.ax.tick_params(direction="in")
        return finish(fig, target)


def _axes3d(fig: Figure, rect: Any = None) -> Any:
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the projection)

    ax = fig.add_subplot(projection="3d") if rect is None else fig.add_axes(rect, projection="3d")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.set_facecolor((1, 1, 1, 0))
        axis.pane.set_edgecolor("0.6")
        axis._axinfo["grid"].update(color="0.85", linewidth=0.4)
    ax.tick_params(axis="both", which="major", pad=0.5, labelsize=7.5)
    ax.tick_params(axis="z", pad=2)
    return ax


def kv_max_surface(pm: Any, pair: Any = "12", path: Any = None, *,
                   direction: str | None = "up", cmap: str = "viridis",
                   elev: float = 28.0, azim: float = -58.0, width: float = 5.6,
                   height: float = 4.4) -> Figure:
    """3-D surface of K_vmax over the parameter plane (paper Fig. 6).

    Parameters
    ----------
    pm : xarray.Dataset
        A result of ``geardyn.parameter_map``.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    direction, cmap, elev, azim, width, height
        Sweep direction; colour map; view angles; figure size.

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
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.6, 0.8], b=[0.5, 1.0])
    >>> from geardyn.plots import kv_max_surface
    >>> len(kv_max_surface(pm, pair="12").axes)        # surface and colour bar
    2
    """
    target = check_path(path)
    require_vars(pm, ["kv_max"], "pm")
    xp, yp = map_axes(pm, "kv_max")
    sub = select_pair(select_direction(pm, direction), as_label(pair))
    xs, ys, kv = _grid(sub, "kv_max", xp, yp)
    kv = kv.astype(float)
    X, Y = np.meshgrid(xs, ys)
    with style():
        fig = new_figure(width, height, layout=None)
        ax = _axes3d(fig, [-0.02, 0.02, 0.80, 0.94])
        finite = np.isfinite(kv)
        vmin = float(np.nanmin(kv)) if finite.any() else 0.0
        vmax = float(np.nanmax(kv)) if finite.any() else 1.0
        surf = ax.plot_surface(X, Y, np.ma.masked_invalid(kv), cmap=cmap, vmin=vmin, vmax=vmax,
                               rstride=1, cstride=1, linewidth=0.15, edgecolor=(0, 0, 0, 0.25),
                               antialiased=True, shade=False, rasterized=True)
        ax.set_xlabel(param_label(pm, xp), labelpad=1)
        ax.set_ylabel(param_label(pm, yp), labelpad=1)
        ax.set_zlabel(r"$K_{v\max}$", labelpad=3)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(f"gear pair {as_label(pair)}", loc="left")
        cax = fig.add_axes([0.88, 0.25, 0.025, 0.5])
        cbar = fig.colorbar(surf, cax=cax)
        cbar.ax.tick_params(direction="in")
        return finish(fig, target)


def bifurcation_stack(pm: Any, pair: Any = "12", path: Any = None, *,
                      direction: str | None = "up", chaos_grey: bool = True,
                      elev: float = 24.0, azim: float = -62.0, width: float = 6.0,
                      height: float = 4.6, marker_size: float | None = None) -> Figure:
    """Stack of sigma_n bifurcation diagrams, one per value of the second parameter,
    in 3-D (paper Fig. 5a); points coloured by impact state (irregular grey).

    Parameters
    ----------
    pm : xarray.Dataset
        A result of ``geardyn.parameter_map``.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    direction, chaos_grey, elev, azim, width, height, marker_size
        Sweep direction; irregular motion grey; view angles; figure and marker size.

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
    >>> opts = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)
    >>> pm = geardyn.parameter_map(geardyn.load("single-pair"), options=opts, omega=[0.6, 0.8], b=[0.5, 1.0])
    >>> from geardyn.plots import bifurcation_stack
    >>> len(bifurcation_stack(pm, pair="12").axes)
    1
    """
    target = check_path(path)
    require_vars(pm, ["poincare_x", "impact_state"], "pm")
    xp, yp = map_axes(pm, "poincare_x")
    sub = select_pair(select_direction(pm, direction), as_label(pair))
    xs, ys, px = _grid(sub, "poincare_x", xp, yp)
    px = px.astype(float).reshape(ys.size, xs.size, -1)
    mc = motion_classes(sub)
    imp = _grid(mc, "impact", xp, yp)[2].astype(float)
    imp[(imp < 0)] = np.nan
    irregular = _grid(mc, "failed", xp, yp)[2].astype(bool)
    if chaos_grey:
        irregular |= _grid(mc, "irregular", xp, yp)[2].astype(bool)
    cls = np.where(irregular | ~np.isfinite(imp), 3, np.nan_to_num(imp, nan=3)).astype(int)
    X = np.broadcast_to(xs[None, :, None], px.shape)
    Y = np.broadcast_to(ys[:, None, None], px.shape)
    finite = np.isfinite(px)
    s = marker_size if marker_size is not None else point_size(int(finite.sum()), 0.3, 4.0)
    with style():
        fig = new_figure(width, height, layout=None)
        ax = _axes3d(fig, [0.0, 0.0, 1.0, 0.93])
        for k, colour in ((3, IRREGULAR_COLOR), (0, IMPACT_COLORS[0]), (1, IMPACT_COLORS[1]),
                          (2, IMPACT_COLORS[2])):
            m = finite & (cls[:, :, None] == k)
            if m.any():
                ax.scatter(X[m], Y[m], px[m], s=s, c=colour, marker="o", linewidths=0,
                           depthshade=False, rasterized=True, label=f"class-{k}")
        ax.set_xlabel(param_label(pm, xp), labelpad=1)
        ax.set_ylabel(param_label(pm, yp), labelpad=1)
        ax.set_zlabel(x_label(pair), labelpad=2)
        if xs.size:
            ax.set_xlim(xs[0], xs[-1])
        if ys.size:
            ax.set_ylim(ys[0], ys[-1])
        ax.view_init(elev=elev, azim=azim)
        fig.legend(handles=impact_handles(include_irregular=chaos_grey), loc="upper center",
                   ncols=4, bbox_to_anchor=(0.5, 0.995))
        return finish(fig, target)
