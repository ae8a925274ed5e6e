"""Run-up figures: the response envelope against speed and a Campbell (waterfall) diagram."""

from __future__ import annotations

from typing import Any

import numpy as np

from geardyn.errors import GeardynInputError
from geardyn.plots._common import FULL_WIDTH, check_path, finish, new_figure, select_pair, style, tag_axes, x_label


def runup_figure(ds: Any, pair: Any = None, quantity: str = "x", orders: int = 4, speed: str = "auto",
                 path: Any = None):
    """Envelope of x and K_v against speed (top) and the spectrogram with mesh orders (bottom).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`geardyn.runup`.
    pair : str, optional
        Mesh to show (default: the first).
    quantity : {"x", "kv"}
        Series whose spectrogram is drawn.
    orders : int
        Mesh orders 1..orders marked on the Campbell diagram (lines f = h Omega_mesh).
    speed : {"auto", "rpm", "omega"}
        Horizontal axis: input rpm (when the input gear's teeth are known) or omega.
    path : str or Path, optional
        Save as PNG, SVG or PDF.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    GeardynInputError
        Not a run-up dataset, an unknown pair, quantity or speed axis.

    Examples
    --------
    >>> import geardyn
    >>> ds = geardyn.runup(geardyn.load("single-pair"), 0.5, 0.52, rate=1e-3, settle=20)
    >>> fig = runup_figure(ds)
    >>> len(fig.axes) >= 2
    True
    """
    if getattr(ds, "attrs", {}).get("kind") != "runup":
        raise GeardynInputError("dataset", getattr(ds, "attrs", {}).get("kind"), "must come from geardyn.runup")
    if quantity not in ("x", "kv"):
        raise GeardynInputError("quantity", quantity, "must be 'x' or 'kv'")
    if speed not in ("auto", "rpm", "omega"):
        raise GeardynInputError("speed", speed, "must be 'auto', 'rpm' or 'omega'")
    target = check_path(path)
    pair = str(ds["pair"].values[0]) if pair is None else str(pair)
    sub = select_pair(ds, pair)
    has_rpm = bool(np.isfinite(ds["rpm"].values).all()) and ds.attrs.get("input_teeth", 0) > 0
    if speed == "rpm" and not has_rpm:
        raise GeardynInputError("speed", "rpm", "needs the input gear's teeth in the gear-train file")
    use_rpm = has_rpm and speed != "omega"
    axis, label = ("rpm", "input speed (rpm)") if use_rpm else ("omega", r"$\omega$")
    with style():
        fig = new_figure(FULL_WIDTH, 5.2)
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[1, 1.4])
        s = sub[axis].values
        top.fill_between(s, sub["x_min"].values, sub["x_max"].values, color="#1f4fd6", alpha=0.35, lw=0,
                         label=f"{x_label(pair)} envelope")
        top.plot(s, sub["x_max"].values, color="#1f4fd6", lw=0.6)
        top.plot(s, sub["x_min"].values, color="#1f4fd6", lw=0.6)
        top.set_ylabel(x_label(pair))
        twin = top.twinx()
        twin.plot(s, sub["kv_max"].values, color="#d62728", lw=0.8, label=r"$K_{v\max}$")
        twin.set_ylabel(r"$K_{v\max}$", color="#d62728")
        tag_axes(top, x=axis, y="displacement")      # for engineering_axes: um left of x, kN right of K_v
        tag_axes(twin, x=axis, y="load")
        tag_axes(bottom, x=axis, y="frequency")      # hertz left of the Campbell diagram
        direction = ds.attrs.get("direction", "up")
        top.set_title(f"run-{direction} of {ds.attrs.get('system', '')}: rate d$\\omega$/d$\\tau$ = "
                      f"{ds.attrs.get('rate', float('nan')):.3g}, mesh {pair}", loc="left")
        name = "spectrum_x" if quantity == "x" else "spectrum_kv"
        if name in ds:
            spec = sub[name].values                     # (window, frequency)
            wx = ds["window_rpm" if use_rpm else "window_omega"].values
            order = np.argsort(wx)
            freq = ds["frequency"].values
            level = np.log10(np.maximum(spec[order], spec.max() * 1e-4 if spec.max() > 0 else 1e-300))
            mesh = bottom.pcolormesh(wx[order], freq, level.T, shading="nearest", cmap="viridis", rasterized=True)
            fig.colorbar(mesh, ax=bottom, label=f"log10 amplitude of {'x' if quantity == 'x' else 'K_v'}", pad=0.01)
            w = ds["window_omega"].values[order]
            for h in range(1, int(orders) + 1):
                bottom.plot(wx[order], h * w, color="white", lw=0.8, ls="--")
                k = len(w) - 1
                if h * w[k] < freq[-1]:
                    bottom.text(wx[order][k], h * w[k], f" {h}x", color="white", fontsize=7, va="bottom", ha="right")
            for wn in np.atleast_1d(ds.attrs.get("natural_frequencies", [])):
                if wn < freq[-1]:
                    bottom.axhline(wn, color="#ff9f1c", lw=0.6, ls=":")
            bottom.set_ylim(0, min(freq[-1], (int(orders) + 1) * float(np.max(w))))
        bottom.set_ylabel(r"frequency / $\omega_n$")
        bottom.set_title("Campbell diagram: mesh orders dashed, natural frequencies dotted", loc="left")
        bottom.set_xlabel(label)
        return finish(fig, target)
