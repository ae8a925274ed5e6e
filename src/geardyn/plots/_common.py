"""Shared pieces of the plotting layer: style, colours, labels, data selection, saving.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no
global backend switch).  Styling is applied through a scoped ``rc_context`` that
covers both building and saving a figure, and every figure is drawn once inside
that context so tick labels created lazily at draw time carry the same fonts.
"""

from __future__ import annotations

import contextlib
import math
import re
from pathlib import Path
from typing import Any, Iterable, Iterator

import matplotlib as mpl
import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from geardyn import schema
from geardyn.errors import GeardynInputError
from geardyn.io import save_figure
from geardyn.schema import Motion, MotionKind

# ----------------------------------------------------------------------------- style

#: Width of a full-width (two-column) journal figure, inches.
FULL_WIDTH = 7.0
#: Width of a single-column figure, inches.
COLUMN_WIDTH = 3.5

STYLE: dict[str, Any] = {
    "font.family": "serif",
    "font.serif": ["STIXGeneral", "DejaVu Serif"],
    "mathtext.fontset": "stix",
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 10.0,
    "xtick.labelsize": 8.5,
    "ytick.labelsize": 8.5,
    "legend.fontsize": 8.0,
    "figure.titlesize": 10.0,
    "axes.linewidth": 0.8,
    "lines.linewidth": 1.0,
    "xtick.direction": "in",
    "ytick.direction": "in",
    "xtick.major.size": 3.5,
    "ytick.major.size": 3.5,
    "xtick.minor.size": 2.0,
    "ytick.minor.size": 2.0,
    "legend.frameon": False,
    "legend.handletextpad": 0.4,
    "legend.columnspacing": 1.2,
    "axes.unicode_minus": True,
    "svg.fonttype": "path",
    "svg.hashsalt": "geardyn",
    "pdf.fonttype": 42,
    "image.interpolation": "nearest",
}

PNG_DPI = 200
#: Resolution of rasterised artists (dense scatters, meshes) inside SVG/PDF files.
VECTOR_RASTER_DPI = 300


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Scoped publication style; restores the caller's rcParams on exit."""
    with mpl.rc_context(STYLE):
        yield


def new_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """A Figure not attached to pyplot (no global state)."""
    fig = Figure(figsize=(width, height), layout=layout)
    if layout == "constrained":
        fig.get_layout_engine().set(w_pad=0.03, h_pad=0.03, hspace=0.02, wspace=0.02)
    return fig


# ------------------------------------------------------------------------- colours

#: Impact state I -> colour, as in the paper (I=0 red, I=1 black, I=2 blue).
IMPACT_COLORS: dict[int, str] = {0: "#d62728", 1: "#000000", 2: "#1f4fd6"}
#: Chaotic / quasi-periodic / irregular / no period found.
IRREGULAR_COLOR = "#c4c4c4"
#: Runs that failed (status other than "ok", e.g. "diverged").
FAILED_COLOR = "#f3e6b3"

IMPACT_NAMES = {0: "no impact", 1: "one flank", 2: "both flanks"}

# Shades per impact family for the nT-I maps, indexed through _N_ORDER, so that a
# label always gets the same colour whatever else is on the map.
_FAMILY_SHADES: dict[int, list[str]] = {
    0: ["#d62728", "#f4a3a3", "#8c1010", "#ee6464", "#5c0000", "#ffd2d2"],
    1: ["#000000", "#8a8a8a", "#474747", "#666666", "#262626", "#a6a6a6"],
    2: ["#1f4fd6", "#9dbcf5", "#0a2473", "#5b8cf0", "#14338f", "#cfe0ff"],
}
_N_ORDER = [1, 2, 4, 8, 3, 16, 6, 5, 32, 7, 12, 10]


def as_label(value: Any) -> str:
    """A classification entry as a clean string ('' for missing / NaN padding)."""
    if value is None:
        return ""
    if isinstance(value, bytes):
        value = value.decode()
    if isinstance(value, (float, np.floating)) and not math.isfinite(float(value)):
        return ""
    text = str(value).strip()
    return "" if text.lower() in ("nan", "none") else text


def labels_array(values: Any) -> np.ndarray:
    arr = np.asarray(values, dtype=object)
    out = np.empty(arr.shape, dtype=object)
    for idx, v in np.ndenumerate(arr):
        out[idx] = as_label(v)
    return out


def _motion_of_label(label: str) -> Motion | None:
    """A stored label as a Motion (files without motion_kind); None if it is no motion."""
    text = as_label(label)
    if not text:
        return None
    if "T-" in text:                       # nT-I: period and impact state only
        n, _, state = text.partition("T-")
        if n.isdigit() and state in ("0", "1", "2"):
            i = int(state)
            return Motion(MotionKind.PERIODIC, int(n), int(i > 0), int(i > 1))
        return None
    try:
        return Motion.from_label(text)
    except GeardynInputError:
        return None


def parse_motion(label: str) -> tuple[int, int] | None:
    """(n, I) of a stored ``n-p-q`` or ``nT-I`` label; None without a period (legacy input)."""
    m = _motion_of_label(label)
    if m is None or not m.is_periodic:
        return None
    return m.period, m.impact_state


def is_irregular(label: str, period: Any = None) -> bool:
    """Irregular (schema.is_irregular) for a stored label; unknown labels count as irregular."""
    m = _motion_of_label(label)
    if m is None:
        return True
    return m.is_irregular or m.kind is MotionKind.DIVERGED


def motion_classes(sub: Any) -> Any:
    """Per point of a result (dims of ``impact_state``): what the plots colour by.

    Returns a Dataset with ``impact`` (I), ``period`` (n), ``irregular`` (the schema's one
    definition), ``periodic`` (a period was found), ``failed`` (the run failed) and
    ``name`` (the status of a failed point, else the motion label), read from the typed
    variables (``motion_kind``, ``period``, ``impact_state``, ``status``); files without
    ``motion_kind`` are read from their labels.
    """
    import xarray as xr

    ref = sub["impact_state"] if "impact_state" in sub else sub["motion"]
    dims = ref.dims
    if "motion_kind" in sub:
        kinds = labels_array(sub["motion_kind"].transpose(*dims).values)
    elif "motion" in sub or "motion_nti" in sub:
        labels = labels_array(sub["motion" if "motion" in sub else "motion_nti"].transpose(*dims).values)
        kinds = np.empty(labels.shape, dtype=object)
        for idx, lab in np.ndenumerate(labels):
            m = _motion_of_label(lab)
            kinds[idx] = m.kind.value if m is not None else ""
    else:
        kinds = np.full(ref.shape, MotionKind.PERIODIC.value, dtype=object)
    period = (np.nan_to_num(np.asarray(sub["period"].transpose(*dims).values, dtype=float), nan=0).astype(int)
              if "period" in sub else np.zeros(ref.shape, dtype=int))
    impact = np.nan_to_num(np.asarray(ref.values if "impact_state" in sub else np.full(ref.shape, -1),
                                      dtype=float), nan=-1).astype(int)
    unknown = kinds == ""
    irregular = np.asarray(schema.is_irregular(kinds, period), dtype=bool) | unknown
    failed = kinds == MotionKind.DIVERGED.value
    source = "motion" if "motion" in sub else ("motion_nti" if "motion_nti" in sub else None)
    names = labels_array(sub[source].transpose(*dims).values) if source else np.full(ref.shape, "", object)
    if "status" in sub:
        status = labels_array(sub["status"].broadcast_like(ref).transpose(*dims).values)
        bad = schema.status_failed(status)
        failed = failed | bad
        names = np.where(bad, status, names)
    periodic = (kinds == MotionKind.PERIODIC.value) & ~failed
    return xr.Dataset({"impact": (dims, impact), "period": (dims, period), "irregular": (dims, irregular & ~failed),
                       "periodic": (dims, periodic), "failed": (dims, failed), "name": (dims, names)},
                      coords={d: sub[d] for d in dims if d in sub.coords})


def nti_color(n: int, impact: int) -> str:
    """The shade of period n within the colour family of impact state I.

    Parameters
    ----------
    n : int
        Response period.
    impact : int
        Impact state I: 0 red family, 1 black, 2 blue.

    Returns
    -------
    str
        A colour; every n of a family gets its own shade.

    Raises
    ------
    KeyError
        For an impact state other than 0, 1 or 2.

    Examples
    --------
    >>> nti_color(1, 0) == IMPACT_COLORS[0], nti_color(2, 0) != nti_color(1, 0)
    (True, True)
    """
    shades = _FAMILY_SHADES[int(impact)]
    idx = _N_ORDER.index(n) if n in _N_ORDER else len(_N_ORDER) + n
    return shades[idx % len(shades)]


def motion_color(label: str, period: Any = None) -> str:
    """The colour of a stored motion label: impact family shade, or grey when irregular.

    Parameters
    ----------
    label : str
        An ``n-p-q`` or ``nT-I`` label, or a motion word (``chaos``, ``QP``, ...).
    period : int, optional
        The response period stored with it (a period above ``schema.LONG_PERIOD`` is irregular).

    Returns
    -------
    str
        A colour of the impact state's family (0 red, 1 black, 2 blue), or
        ``IRREGULAR_COLOR``.

    Raises
    ------
    GeardynInputError
        Not raised for unknown labels: they are drawn as irregular.

    Examples
    --------
    >>> motion_color("chaos") == IRREGULAR_COLOR, motion_color("1-1-0") == nti_color(1, 1)
    (True, True)
    """
    if is_irregular(label, period):
        return IRREGULAR_COLOR
    n, impact = parse_motion(label)  # type: ignore[misc]
    return nti_color(n, impact)


def text_color_on(background: str) -> str:
    r, g, b, _ = to_rgba(background)
    luminance = 0.2126 * r + 0.7152 * g + 0.0722 * b
    return "white" if luminance < 0.45 else "black"


def impact_handles(include_irregular: bool = True, markersize: float = 5.0) -> list[Line2D]:
    handles = [
        Line2D([], [], ls="", marker="o", markersize=markersize, markeredgewidth=0,
               color=IMPACT_COLORS[i], label=f"$I={i}$ {IMPACT_NAMES[i]}")
        for i in (0, 1, 2)
    ]
    if include_irregular:
        handles.append(Line2D([], [], ls="", marker="o", markersize=markersize,
                              markeredgewidth=0, color=IRREGULAR_COLOR, label="irregular"))
    return handles


# -------------------------------------------------------------------------- labels

_GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "kappa",
          "lambda", "mu", "nu", "xi", "rho", "sigma", "tau", "phi", "chi", "psi", "omega",
          "Omega", "Gamma", "Delta", "Phi", "Psi"}
_SYMBOLS = {"b": r"$b$", "ka": r"$K_a$", "Ka": r"$K_a$", "kv": r"$K_v$", "psi0": r"$\psi_0$",
            "xi_n": r"$\xi_n$", "xin": r"$\xi_n$", "b_bearing": r"$b_i$", "bi": r"$b_i$"}


def _math_escape(text: str) -> str:
    return re.sub(r"([_$%#&{}\\^])", r"\\\1", text)


def param_label(ds: Any, name: str) -> str:
    """Axis label for a swept parameter: coordinate attrs ``latex``/``units`` win,
    then known symbols (omega -> $\\omega$, b -> $b$), else the name itself."""
    attrs = {}
    if ds is not None and name in getattr(ds, "coords", {}):
        attrs = dict(ds[name].attrs)
    label = attrs.get("latex") or attrs.get("label")
    if not label:
        if name in _SYMBOLS:
            label = _SYMBOLS[name]
        elif name in _GREEK:
            label = rf"$\{name}$"
        elif "_" in name and name.split("_", 1)[0] in _GREEK:
            head, tail = name.split("_", 1)
            label = rf"$\{head}_{{\mathrm{{{_math_escape(tail)}}}}}$"
        else:
            label = name
    units = attrs.get("units")
    if units and str(units).strip() not in ("", "1", "-", "dimensionless"):
        label = f"{label} ({units})"
    return str(label)


def param_symbol(ds: Any, name: str) -> str:
    """The bare math symbol of a parameter, for titles ('$\\omega$')."""
    label = param_label(ds, name)
    return label.split(" (", 1)[0]


def pair_sub(pair: Any) -> str:
    text = str(pair)
    return text if re.fullmatch(r"[A-Za-z0-9]+", text) else rf"\mathrm{{{_math_escape(text)}}}"


def x_label(pair: Any) -> str:
    return rf"$x_{{{pair_sub(pair)}}}$"


def v_label(pair: Any) -> str:
    return rf"$\dot x_{{{pair_sub(pair)}}}$"


def fmt_number(value: float) -> str:
    return f"{float(value):.6g}"


def panel_letter(index: int) -> str:
    letters = "abcdefghijklmnopqrstuvwxyz"
    return f"({letters[index]})" if index < len(letters) else f"({index + 1})"


# ---------------------------------------------------------------- data selection

def require_vars(ds: Any, names: Iterable[str], field: str) -> None:
    missing = [n for n in names if n not in ds.variables]
    if missing:
        raise GeardynInputError(field, sorted(ds.data_vars)[:12],
                                f"dataset must contain variable(s) {missing}")


def pair_labels(ds: Any) -> list[str]:
    if "pair" not in ds.coords and "pair" not in ds.dims:
        raise GeardynInputError("pair", None, "dataset has no 'pair' dimension")
    if "pair" in ds.coords:
        return [as_label(p) for p in np.atleast_1d(ds["pair"].values)]
    return [str(i) for i in range(ds.sizes["pair"])]


def select_pair(ds: Any, pair: Any) -> Any:
    labels = pair_labels(ds)
    key = as_label(pair)
    if key not in labels:
        raise GeardynInputError("pair", pair, f"must be one of {labels}")
    if "pair" not in ds.dims:  # already a scalar selection
        return ds
    return ds.isel(pair=labels.index(key))


def select_direction(ds: Any, direction: str | None) -> Any:
    if "direction" not in ds.dims:
        return ds
    values = [as_label(v) for v in ds["direction"].values] if "direction" in ds.coords else []
    if direction is None:
        return ds.isel(direction=0)
    if direction not in values:
        raise GeardynInputError("direction", direction, f"must be one of {values}")
    return ds.isel(direction=values.index(direction))


def directions(ds: Any) -> list[str]:
    if "direction" not in ds.dims or "direction" not in ds.coords:
        return []
    return [as_label(v) for v in ds["direction"].values]


def sweep_parameter(bd: Any) -> str:
    name = bd.attrs.get("parameter") or bd.attrs.get("x_parameter")
    if not name:
        raise GeardynInputError("bd.attrs['parameter']", None,
                                "bifurcation dataset must name its swept parameter")
    name = str(name)
    if name not in bd.coords:
        raise GeardynInputError("bd.attrs['parameter']", name,
                                "must name a coordinate of the dataset")
    return name


def cell_edges(centres: np.ndarray) -> np.ndarray:
    """Edges of cells centred on (sorted) ``centres``: midpoints, ends extended by half a step."""
    c = np.asarray(centres, dtype=float)
    if c.size == 0:
        return np.array([0.0, 1.0])
    if c.size == 1:
        half = 0.5 * (abs(c[0]) * 0.05 or 0.5)
        return np.array([c[0] - half, c[0] + half])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def runs(labels: list[str]) -> list[tuple[int, int, str]]:
    """Contiguous runs of equal labels as (first, last, label), indices inclusive."""
    out: list[tuple[int, int, str]] = []
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            out.append((start, i - 1, labels[start]))
            start = i
    return out


def point_size(n_points: int, small: float = 0.6, large: float = 6.0) -> float:
    if n_points <= 0:
        return large
    return float(np.clip(3000.0 / n_points, small, large))


# ------------------------------------------------------------------------ saving

_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def check_path(path: Any) -> Path | None:
    """Validate an output path before any work is done; None means 'do not save'."""
    if path is None:
        return None
    try:
        target = Path(path)
    except TypeError:
        raise GeardynInputError("path", path, "must be a file path") from None
    if target.suffix.lower() not in _FORMATS:
        raise GeardynInputError("path", str(path),
                                "file suffix must be one of .png, .svg, .pdf")
    return target


def finish(fig: Figure, target: Path | None) -> Figure:
    """Lay out and draw once inside the style context (so lazily created ticks get the
    style), saving if asked. Returns the figure."""
    if target is None:
        fig.draw_without_rendering()
        return fig
    fmt = _FORMATS[target.suffix.lower()]
    metadata = {"png": {"Software": "geardyn/matplotlib"},
                "svg": {"Date": None},
                "pdf": {"CreationDate": None}}[fmt]
    # constrained layout already keeps every artist inside the canvas; figures without a
    # layout engine (3-D) are cropped to their content instead.
    tight = fig.get_layout_engine() is None
    save_figure(fig, target, dpi=PNG_DPI if fmt == "png" else VECTOR_RASTER_DPI,
                bbox_inches="tight" if tight else None, pad_inches=0.04, metadata=metadata,
                facecolor="white")     # geardyn.io: atomic, never over someone else's file
    return fig


#: what an axis can show, for engineering_axes
AXIS_ROLES = ("omega", "displacement", "load", "frequency")


def tag_axes(ax: Any, x: str | None = None, y: str | None = None) -> None:
    """Record what the x and y axes of `ax` show (one of AXIS_ROLES, or a parameter name)."""
    roles = dict(getattr(ax, "_geardyn_roles", {}))
    if x is not None:
        roles["x"] = x
    if y is not None:
        roles["y"] = y
    ax._geardyn_roles = roles


def axis_role(ax: Any, which: str) -> str | None:
    """What axis `which` ("x" or "y") of `ax` shows, as recorded by the plot function."""
    return getattr(ax, "_geardyn_roles", {}).get(which)


def _is_backlash(role: str | None) -> bool:
    return role == "b" or (role is not None and role.startswith("b_n"))


def _right_extent(ax: Any, renderer: Any) -> float:
    """Points from the right spine of `ax` to the right edge of everything drawn beside it
    (its own tick labels and label, e.g. a colour bar's, and the secondary axes there)."""
    x1 = ax.get_window_extent(renderer).x1
    right = x1
    for artist in [ax.yaxis] + list(ax.child_axes):
        bbox = artist.get_tightbbox(renderer)
        if bbox is not None and bbox.width > 0:
            right = max(right, bbox.x1)
    return (right - x1) * 72.0 / ax.figure.dpi


def engineering_axes(fig: Figure, rpm_per_omega: float, um_per_x: float, newton_per_kv: float,
                     speed_label: str = "input speed (rpm)", hz_per_frequency: float = float("nan")) -> Figure:
    """Secondary axes in engineering units on a figure of this module: input speed (rpm) on
    top of the topmost panel of an omega axis, mesh force (kN) beside K_v (a colour bar of
    K_vmax included), micrometres beside x and beside a backlash (b) axis, on either side,
    hertz beside a dimensionless frequency axis (a Campbell diagram's).
    The axes are found by the roles the plot functions recorded (tag_axes).

    A new axis on the right is set outward past whatever is drawn there already (a colour
    bar's ticks and label, the ``+-b`` marks), so the two never overlap.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure returned by a geardyn.plots function.
    rpm_per_omega, um_per_x, newton_per_kv : float
        Input shaft speed per unit omega (NaN: no speed axis), micrometres per unit x,
        newtons per unit K_v (``geardyn.model.describe.engineering_units``). Backlash is
        measured in units of b_c like x, so `um_per_x` also converts b.
    speed_label : str
        Label of the rpm axis (``geardyn.units`` converts any gear's speed).
    hz_per_frequency : float
        Hertz per unit of dimensionless frequency, omega_n / (2 pi) (``mesh_hz_per_omega`` of
        ``engineering_units``); NaN (the default) leaves the hertz axis out.

    Returns
    -------
    Figure
        The same figure.

    Raises
    ------
    Nothing of its own: axes without a recorded role are left as they are, and a NaN
    ``rpm_per_omega`` leaves the speed axis out.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.plots import phase_diagram
    >>> run = geardyn.simulate(geardyn.load("single-pair"), 0.75, transient=20, periods=2)
    >>> fig = engineering_axes(phase_diagram(run), float("nan"), 10.0, 1000.0)
    >>> len(fig.axes) >= 1
    True
    """
    rpm, um, newton = rpm_per_omega, um_per_x, newton_per_kv
    flat = [ax for ax in fig.axes if ax.name == "rectilinear" and ax.get_visible()
            and not getattr(ax, "_geardyn_secondary", False)]
    micrometres = (lambda x: x * um, lambda m: m / um)
    with style():
        # one top axis over a stack of panels sharing an omega or backlash x axis: on the topmost
        for is_role, convert, label in (
                (lambda r: r == "omega", (lambda w: w * rpm, lambda n: n / rpm), speed_label),
                (_is_backlash, micrometres, r"half backlash B ($\mu$m)")):
            tagged = [ax for ax in flat if is_role(axis_role(ax, "x"))]
            if not tagged or (label == speed_label and rpm != rpm):
                continue
            xlim = tagged[0].get_xlim()
            same = [ax for ax in tagged if np.allclose(ax.get_xlim(), xlim)]
            top = max(same, key=lambda ax: ax.get_position().y1)
            sec = top.secondary_xaxis("top", functions=convert)
            sec.set_xlabel(label, fontsize="small")
            sec._geardyn_secondary = True
        for ax in flat:
            if axis_role(ax, "x") == "displacement":
                sec = ax.secondary_xaxis("top", functions=micrometres)
                sec.set_xlabel(r"displacement ($\mu$m)", fontsize="small")
                sec._geardyn_secondary = True
        renderer = None
        for ax in flat:
            role = axis_role(ax, "y")
            twinned = len(ax._twinned_axes.get_siblings(ax)) > 1     # its right side belongs to the twin
            if role == "frequency" and hz_per_frequency == hz_per_frequency:
                # left, outside the dimensionless axis: the right side holds the colour bar
                hz = hz_per_frequency
                sec = ax.secondary_yaxis("left", functions=(lambda f: f * hz, lambda h: h / hz))
                sec.set_ylabel("frequency (Hz)", fontsize="small")
                sec.spines["left"].set_position(("outward", 40))
                sec._geardyn_secondary = True
                continue
            if _is_backlash(role) or (role == "displacement" and twinned):
                # left, outside the b axis: the right side of a map holds its legend or colour bar
                sec = ax.secondary_yaxis("left", functions=micrometres)
                sec.set_ylabel(r"half backlash B ($\mu$m)" if _is_backlash(role) else r"displacement ($\mu$m)",
                               fontsize="small")
                sec.spines["left"].set_position(("outward", 40))
                sec._geardyn_secondary = True
                continue
            if role not in ("load", "displacement"):
                continue
            if renderer is None:                 # tick labels and text measured once, in points
                fig.draw_without_rendering()
                renderer = fig._get_renderer()
            outward = max(14.0, _right_extent(ax, renderer) + 6.0)
            if role == "load":
                sec = ax.secondary_yaxis("right", functions=(lambda k: k * newton / 1e3, lambda f: f * 1e3 / newton))
                sec.set_ylabel("mesh force (kN)", fontsize="small")
            else:
                sec = ax.secondary_yaxis("right", functions=micrometres)
                sec.set_ylabel(r"displacement ($\mu$m)", fontsize="small")
            sec.spines["right"].set_position(("outward", outward))
            sec._geardyn_secondary = True
            ax._geardyn_right_axis = True
    return fig


def mark_backlash_along(ax: Any, sub: Any, param: str) -> None:
    """The clearance +-b of one mesh on a sweep's diagram: dashed lines at +-b when it is
    fixed (``mark_backlash``), dashed curves +-b(parameter) when the sweep changes it (a
    sweep over b, b_n* or a parameter that sets them)."""
    gap = np.asarray(sub["backlash"].values, dtype=float)
    if gap.ndim == 0 or gap.size == 1:
        mark_backlash(ax, float(gap.ravel()[0]), axis="y")
        return
    xs = np.asarray(sub[param].values, dtype=float)
    order = np.argsort(xs)
    line_kw = dict(ls=(0, (4, 3)), lw=0.7, color="0.35", zorder=1.5)
    ax.plot(xs[order], gap.ravel()[order], **line_kw)
    ax.plot(xs[order], -gap.ravel()[order], **line_kw)


def mark_backlash(ax: Any, b: float, axis: str = "y", label_side: str | None = None) -> None:
    """Dashed lines at +b and -b, labelled on a secondary axis outside the plot.

    ``axis="y"``: horizontal lines (bifurcation diagrams, x(tau)); labels on the right.
    ``axis="x"``: vertical lines (phase diagrams); labels on the top.
    """
    if b is None or not math.isfinite(float(b)):
        return
    b = abs(float(b))
    line_kw = dict(ls=(0, (4, 3)), lw=0.7, color="0.35", zorder=1.5)
    if axis == "y":
        ax.axhline(b, **line_kw)
        ax.axhline(-b, **line_kw)
    else:
        ax.axvline(b, **line_kw)
        ax.axvline(-b, **line_kw)
    lo, hi = ax.get_ylim() if axis == "y" else ax.get_xlim()
    span = abs(hi - lo) or 1.0
    if 2 * b / span < 0.09:
        ticks, texts = [0.0], [r"$\pm b$"]
    else:
        ticks, texts = [-b, b], [r"$-b$", r"$b$"]
    if axis == "y":
        sec = ax.secondary_yaxis(label_side or "right")
        sec.set_yticks(ticks, labels=texts)
    else:
        sec = ax.secondary_xaxis(label_side or "top")
        sec.set_xticks(ticks, labels=texts)
    sec.tick_params(length=2.5, pad=1.5, labelsize=8.5, direction="in")
