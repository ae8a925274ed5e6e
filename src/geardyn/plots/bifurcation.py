"""One-parameter sweeps: bifurcation diagrams (Fig. 2a-c, Fig. 7), K_vmax (Fig. 2d),
hysteresis from up/down sweeps (Fig. 3)."""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from geardyn.errors import GeardynInputError
from geardyn.plots._common import (
    FULL_WIDTH,
    IMPACT_COLORS,
    IRREGULAR_COLOR,
    FAILED_COLOR,
    as_label,
    cell_edges,
    check_path,
    directions,
    finish,
    impact_handles,
    labels_array,
    mark_backlash,
    mark_backlash_along,
    motion_classes,
    new_figure,
    pair_labels,
    panel_letter,
    param_label,
    param_symbol,
    point_size,
    require_vars,
    runs,
    select_direction,
    select_pair,
    style,
    sweep_parameter,
    tag_axes,
    text_color_on,
    x_label,
)

__all__ = ["bifurcation_diagram", "kv_max_diagram", "hysteresis_diagram"]

#: Colours / markers of the two sweep directions in the hysteresis diagram.
SWEEP_STYLE = {
    "up": dict(color="#e08000", marker=">", label="increasing"),
    "down": dict(color="#5d3a9b", marker="<", label="decreasing"),
}
#: Line colours / markers of the meshes in the K_vmax diagram.
MESH_STYLES = [
    dict(color="#1b9e77", marker="o", ls="-"),
    dict(color="#d95f02", marker="s", ls="--"),
    dict(color="#7570b3", marker="^", ls="-."),
    dict(color="#e7298a", marker="D", ls=":"),
    dict(color="#66a61e", marker="v", ls="-"),
]


def _sorted_sweep(sub: Any, param: str) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(sub[param].values, dtype=float)
    order = np.argsort(p, kind="stable")
    return p[order], order


def _point_classes(sub: Any, param: str, chaos_grey: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per parameter value: class 0/1/2 (impact state) or 3 (irregular or failed)."""
    p, order = _sorted_sweep(sub, param)
    mc = motion_classes(sub).transpose(param)
    imp = mc["impact"].values[order]
    grey = (mc["irregular"].values[order] if chaos_grey else np.zeros(p.size, dtype=bool)) | mc["failed"].values[order]
    cls = np.where(grey | ~np.isin(imp, (0, 1, 2)), 3, imp)
    return cls.astype(int), order


def _scatter_sections(ax: Any, sub: Any, param: str, chaos_grey: bool,
                      size: float | None = None) -> int:
    """sigma_n points vs the parameter, one scatter per colour class. Returns #points."""
    p, order = _sorted_sweep(sub, param)
    px = np.asarray(sub["poincare_x"].transpose(param, ...).values, dtype=float)
    px = px.reshape(px.shape[0], -1)[order]
    cls, _ = _point_classes(sub, param, chaos_grey)
    total = int(np.isfinite(px).sum())
    s = point_size(total) if size is None else size
    for k, colour, name in ((3, IRREGULAR_COLOR, "irregular"), (0, IMPACT_COLORS[0], "I=0"),
                            (1, IMPACT_COLORS[1], "I=1"), (2, IMPACT_COLORS[2], "I=2")):
        rows = np.flatnonzero(cls == k)
        if rows.size == 0:
            continue
        xs = np.repeat(p[rows], px.shape[1])
        ys = px[rows].ravel()
        ok = np.isfinite(ys)
        if not ok.any():
            continue
        ax.scatter(xs[ok], ys[ok], s=s, c=colour, marker="o", linewidths=0,
                   rasterized=total > 2000, zorder=2, label=name, gid=f"impact-{name}")
    return total


def _motion_strip(ax: Any, sub: Any, param: str) -> list[tuple[Any, float, float]]:
    """Coloured cells naming contiguous motion regions. Returns (text, x0, x1) for fitting."""
    p, order = _sorted_sweep(sub, param)
    edges = cell_edges(p)
    mc = motion_classes(sub).transpose(param)
    names = [str(n) or "?" for n in mc["name"].values[order]]
    failed, irregular, impact = (mc[k].values[order] for k in ("failed", "irregular", "impact"))
    texts = []
    for first, last, name in runs(names):
        if failed[first]:
            colour = FAILED_COLOR
        elif irregular[first] or impact[first] not in (0, 1, 2):
            colour = IRREGULAR_COLOR
        else:  # the paper's impact-state colours; regions are separated by white edges
            colour = IMPACT_COLORS[int(impact[first])]
        x0, x1 = edges[first], edges[last + 1]
        ax.axvspan(x0, x1, ymin=0, ymax=1, facecolor=colour, edgecolor="white", linewidth=0.6)
        t = ax.text(0.5 * (x0 + x1), 0.5, name, ha="center", va="center", fontsize=6.5,
                    color=text_color_on(colour), clip_on=True, zorder=3)
        texts.append((t, x0, x1))
    ax.set_ylim(0, 1)
    ax.set_yticks([])
    return texts


def _hide_unfitting(fig: Figure, texts: list[tuple[Any, float, float]]) -> None:
    """Leave a strip label visible only when it fits inside its region."""
    if not texts:
        return
    fig.draw_without_rendering()
    for text, x0, x1 in texts:
        ax = text.axes
        (px0, _), (px1, _) = ax.transData.transform([(x0, 0.0), (x1, 0.0)])
        width = text.get_window_extent().width
        text.set_visible(width + 4.0 <= abs(px1 - px0))


def bifurcation_diagram(bd: Any, pair: Any = None, direction: str = "up", path: Any = None, *,
                        chaos_grey: bool = True, strip: bool = True,
                        width: float = FULL_WIDTH, panel_height: float = 2.1,
                        marker_size: float | None = None) -> Figure:
    """Global bifurcation diagram of sigma_n points vs the swept parameter (paper Fig. 2a-c;
    also Fig. 7 for a parameter-map slice).

    One panel per mesh (``pair=None`` = all meshes; a label or a list of labels selects),
    points coloured by impact state (I=0 red, I=1 black, I=2 blue; irregular grey when
    ``chaos_grey``), dashed lines at x = +-b, and under each panel a strip naming the
    contiguous ``motion`` regions (regions too narrow for their label are only coloured).

    Parameters
    ----------
    bd : xarray.Dataset
        A result of ``geardyn.bifurcation`` (or a map slice with ``parameter``).
    pair : str, list of str or None
        Meshes to draw (None: all).
    direction : str
        ``"up"`` or ``"down"``.
    path : path, optional
        Where to save the figure.
    chaos_grey, strip, width, panel_height, marker_size
        Irregular motion grey; the motion strip; figure size; marker size.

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
    >>> bd = geardyn.bifurcation(geardyn.load("single-pair"), "omega", [0.6, 0.7, 0.8], "both", options=opts)
    >>> from geardyn.plots import bifurcation_diagram
    >>> len(bifurcation_diagram(bd, pair="12").axes)        # panel and motion strip
    2
    """
    target = check_path(path)
    require_vars(bd, ["poincare_x", "impact_state"], "bd")
    param = sweep_parameter(bd)
    data = select_direction(bd, direction)
    pairs = pair_labels(bd) if pair is None else (
        [as_label(p) for p in pair] if isinstance(pair, (list, tuple)) else [as_label(pair)])
    if not pairs:
        raise GeardynInputError("pair", pair, "must name at least one mesh")
    show_strip = strip and "motion" in bd
    with style():
        fig = new_figure(width, panel_height * len(pairs) + 0.5)
        ratios = []
        for _ in pairs:
            ratios += [1.0, 0.11] if show_strip else [1.0]
        gs = fig.add_gridspec(len(ratios), 1, height_ratios=ratios)
        main_axes, strip_texts, first = [], [], None
        for k, label in enumerate(pairs):
            sub = select_pair(data, label)
            row = 2 * k if show_strip else k
            ax = fig.add_subplot(gs[row, 0], sharex=first)
            first = first or ax
            main_axes.append(ax)
            _scatter_sections(ax, sub, param, chaos_grey, marker_size)
            ax.set_ylabel(x_label(label))
            tag_axes(ax, x=param, y="displacement")
            ax.set_title(f"{panel_letter(k)} gear pair {label}" if len(pairs) > 1
                         else f"gear pair {label}", loc="left")
            p = np.asarray(sub[param].values, dtype=float)
            if p.size:
                edges = cell_edges(np.sort(p))
                ax.set_xlim(edges[0], edges[-1])
            if "backlash" in sub:
                mark_backlash_along(ax, sub, param)
            bottom = ax
            if show_strip:
                sax = fig.add_subplot(gs[row + 1, 0], sharex=first)
                strip_texts += _motion_strip(sax, sub, param)
                sax.set_ylabel("motion", rotation=0, ha="right", va="center", fontsize=8)
                tag_axes(sax, x=param)
                sax.tick_params(axis="x", direction="out", length=2.5)
                ax.tick_params(axis="x", labelbottom=False)
                bottom = sax
            if k < len(pairs) - 1:
                bottom.tick_params(axis="x", labelbottom=False)
                if show_strip:
                    bottom.tick_params(axis="x", length=0)
            else:
                bottom.set_xlabel(param_label(bd, param))
        if direction is not None and directions(bd):
            sym = param_symbol(bd, param)
            word = "increasing" if direction == "up" else "decreasing"
            main_axes[0].set_title(f"{word} {sym}", loc="right")
        fig.legend(handles=impact_handles(include_irregular=chaos_grey),
                   loc="outside upper center", ncols=4)
        _hide_unfitting(fig, strip_texts)
        return finish(fig, target)


def kv_max_diagram(bd: Any, path: Any = None, *, direction: str = "up",
                   pair: Any = None, width: float = FULL_WIDTH, height: float = 2.8) -> Figure:
    """Maximum dynamic load coefficient K_vmax of the meshes vs the swept parameter
    (paper Fig. 2d). One line per mesh; failed runs (NaN) leave gaps.

    Parameters
    ----------
    bd : xarray.Dataset
        A result of ``geardyn.bifurcation``.
    path : path, optional
        Where to save the figure.
    direction, pair, width, height
        Sweep direction, meshes (None: all) and figure size.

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
    >>> bd = geardyn.bifurcation(geardyn.load("single-pair"), "omega", [0.6, 0.7, 0.8], "both", options=opts)
    >>> from geardyn.plots import kv_max_diagram
    >>> len(kv_max_diagram(bd).axes)
    1
    """
    target = check_path(path)
    require_vars(bd, ["kv_max"], "bd")
    param = sweep_parameter(bd)
    data = select_direction(bd, direction)
    pairs = pair_labels(bd) if pair is None else (
        [as_label(p) for p in pair] if isinstance(pair, (list, tuple)) else [as_label(pair)])
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        for k, label in enumerate(pairs):
            sub = select_pair(data, label)
            p, order = _sorted_sweep(sub, param)
            kv = np.asarray(sub["kv_max"].transpose(param).values, dtype=float)[order]
            st = MESH_STYLES[k % len(MESH_STYLES)]
            ax.plot(p, kv, color=st["color"], ls=st["ls"], lw=0.9, marker=st["marker"],
                    markersize=3.0, markeredgewidth=0, markevery=max(1, p.size // 30),
                    label=f"gear pair {label}")
        ax.set_xlabel(param_label(bd, param))
        ax.set_ylabel(r"$K_{v\max}$")
        tag_axes(ax, x=param, y="load")
        ax.legend(loc="best", ncols=min(len(pairs), 3))
        if direction is not None and directions(bd):
            word = "increasing" if direction == "up" else "decreasing"
            ax.set_title(f"{word} {param_symbol(bd, param)}", loc="right")
        return finish(fig, target)


def _coexistence(bd: Any, pair: str) -> list[tuple[float, float, str, str]]:
    if "coexistence_start" not in bd or "interval" not in bd.dims or bd.sizes["interval"] == 0:
        return []
    starts = np.asarray(bd["coexistence_start"].values, dtype=float)
    ends = np.asarray(bd["coexistence_end"].values, dtype=float)
    pairs = labels_array(bd["coexistence_pair"].values) if "coexistence_pair" in bd \
        else np.array([pair] * starts.size, dtype=object)
    ups = labels_array(bd["coexistence_up"].values) if "coexistence_up" in bd \
        else np.array([""] * starts.size, dtype=object)
    downs = labels_array(bd["coexistence_down"].values) if "coexistence_down" in bd \
        else np.array([""] * starts.size, dtype=object)
    out = []
    for s, e, pr, u, d in zip(starts, ends, pairs, ups, downs):
        if pr == pair and np.isfinite(s) and np.isfinite(e):
            out.append((min(s, e), max(s, e), u, d))
    return sorted(out)


def _stack_annotations(fig: Figure, notes: Sequence[Any], step: float = 22.0) -> None:
    """Move annotations that overlap an earlier one up by a level until none overlap."""
    if len(notes) < 2:
        return
    levels = [0] * len(notes)
    for _ in range(len(notes)):
        fig.draw_without_rendering()
        boxes = [n.get_window_extent() for n in notes]
        moved = False
        for i in range(1, len(notes)):
            for j in range(i):
                if levels[j] == levels[i] and boxes[i].overlaps(boxes[j]):
                    levels[i] += 1
                    notes[i].set_position((0, 3 + step * levels[i]))
                    moved = True
                    break
        if not moved:
            return


def hysteresis_diagram(bd: Any, pair: Any = "12", path: Any = None, *,
                       width: float = FULL_WIDTH, height: float = 3.0,
                       marker_size: float | None = None) -> Figure:
    """Up and down sweeps superposed, with each coexistence (hysteresis) interval of the
    mesh shaded and annotated with the motion found on each sweep (paper Fig. 3).

    Parameters
    ----------
    bd : xarray.Dataset
        A result of ``geardyn.bifurcation`` swept both ways.
    pair : str
        The mesh.
    path : path, optional
        Where to save the figure.
    width, height, marker_size
        Figure and marker size.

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
    >>> bd = geardyn.bifurcation(geardyn.load("single-pair"), "omega", [0.6, 0.7, 0.8], "both", options=opts)
    >>> from geardyn.plots import hysteresis_diagram
    >>> len(hysteresis_diagram(bd, pair="12").axes)
    1
    """
    target = check_path(path)
    require_vars(bd, ["poincare_x"], "bd")
    param = sweep_parameter(bd)
    label = as_label(pair)
    sweep_dirs = directions(bd) or [None]
    with style():
        fig = new_figure(width, height)
        ax = fig.add_subplot()
        handles = []
        for direction in sweep_dirs:
            sub = select_pair(select_direction(bd, direction), label)
            p, order = _sorted_sweep(sub, param)
            px = np.asarray(sub["poincare_x"].transpose(param, ...).values, dtype=float)
            px = px.reshape(px.shape[0], -1)[order]
            xs = np.repeat(p, px.shape[1])
            ys = px.ravel()
            ok = np.isfinite(ys)
            st = SWEEP_STYLE.get(direction or "up", SWEEP_STYLE["up"])
            s = marker_size if marker_size is not None else point_size(int(ok.sum()), 2.0, 8.0)
            filled = direction != "down"  # the down sweep is drawn open, on top
            ax.scatter(xs[ok], ys[ok], s=s if filled else 1.6 * s, marker=st["marker"],
                       facecolors=st["color"] if filled else "none", edgecolors=st["color"],
                       linewidths=0 if filled else 0.6, zorder=2 if filled else 3,
                       rasterized=ok.sum() > 2000, label=direction or "sweep")
            word = st["label"] if direction else "sweep"
            handles.append(Line2D([], [], ls="", marker=st["marker"], markersize=5,
                                  markerfacecolor=st["color"] if filled else "none",
                                  markeredgecolor=st["color"],
                                  markeredgewidth=0 if filled else 0.8,
                                  label=f"{word} {param_symbol(bd, param)}"))
        p_all = np.asarray(bd[param].values, dtype=float)
        if p_all.size:
            edges = cell_edges(np.sort(p_all))
            ax.set_xlim(edges[0], edges[-1])
        if "backlash" in bd:
            mark_backlash_along(ax, select_pair(bd, label), param)
        notes = []
        lo, hi = ax.get_xlim()
        for s0, s1, up, down in _coexistence(bd, label):
            if s1 < lo or s0 > hi:  # interval outside the plotted range (a sliced sweep)
                continue
            s0, s1 = max(s0, lo), min(s1, hi)
            ax.axvspan(s0, s1, facecolor="#ffd24d", alpha=0.35, edgecolor="#b08800",
                       linewidth=0.6, zorder=0.5)
            text = "\n".join(t for t in (f"up: {up}" if up else "",
                                         f"down: {down}" if down else "") if t)
            notes.append(ax.annotate(text or "coexistence", xy=(0.5 * (s0 + s1), 1.0),
                                     xycoords=ax.get_xaxis_transform(), xytext=(0, 3),
                                     textcoords="offset points", ha="center", va="bottom",
                                     fontsize=7, linespacing=1.1, annotation_clip=False,
                                     arrowprops=dict(arrowstyle="-", lw=0.5, color="#b08800",
                                                     shrinkA=0, shrinkB=0)))
        if notes:
            handles.append(Patch(facecolor="#ffd24d", alpha=0.35, edgecolor="#b08800",
                                 linewidth=0.6, label="coexistence"))
        sym = param_symbol(bd, param)
        ax.set_xlabel(sym[:-1] + r"^{\leftrightarrow}$" if sym.endswith("$") else sym)
        ax.set_ylabel(x_label(label))
        tag_axes(ax, x=param, y="displacement")
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
        _stack_annotations(fig, notes)
        return finish(fig, target)
