"""One-page summary of a backlash design chart, as HTML (chart embedded) or PDF."""

from __future__ import annotations

import base64
import html
import io as _io
from pathlib import Path

import numpy as np

from geardyn.errors import GeardynInputError

#: marks an HTML summary as geardyn's (geardyn.io replaces only its own files)
HTML_MARKER = "<!-- geardyn_output: backlash design summary -->"


def _table_rows(ds) -> list[tuple[str, str, str, str]]:
    from geardyn.sweeps.design import REASONS

    rows = []
    rpms = ds["rpm"].values
    for k, um in enumerate(ds["backlash_um"].values):
        safe = ds["safe"].values[k]
        frac = float(ds["safe_fraction"].values[k])
        if safe.all():
            rows.append((f"{um:.6g}", f"{frac:.0%}", "all", ""))
            continue
        j = int(np.argmin(safe))
        why = ", ".join(r.replace("_", "-") for r in REASONS if bool(ds[r].values[k, j]))
        speeds = rpms[safe]
        where = f"{speeds.min():.6g} to {speeds.max():.6g} rpm (not all)" if speeds.size else "none"
        rows.append((f"{um:.6g}", f"{frac:.0%}", where, f"{rpms[j]:.6g} rpm: {why}"))
    return rows


def _chart_png(ds) -> bytes:
    from geardyn.plots.design import design_chart

    fig = design_chart(ds)
    buf = _io.BytesIO()
    fig.savefig(buf, format="png", dpi=150)
    return buf.getvalue()


def summary_html(ds) -> str:
    """The HTML page (chart embedded as PNG, the recommendation, the table per backlash).

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.backlash_design` result.

    Returns
    -------
    str
        A self-contained HTML document.
    """
    from geardyn.sweeps.design import design_summary

    lines = design_summary(ds)
    a = ds.attrs
    png = base64.b64encode(_chart_png(ds)).decode()
    rows = "".join(f"<tr><td>{html.escape(b)}</td><td>{html.escape(f)}</td><td>{html.escape(w)}</td>"
                   f"<td>{html.escape(r)}</td></tr>" for b, f, w, r in _table_rows(ds))
    lo, hi = a["recommended_min_um"], a["recommended_max_um"]
    verdict = (f"<p class='ok'>Recommended half backlash: <b>{lo:.6g} to {hi:.6g} &micro;m</b> "
               f"(total play {2 * lo:.6g} to {2 * hi:.6g} &micro;m), safe over the whole speed range.</p>"
               if lo == lo else "<p class='bad'>No backlash in the range is safe over the whole speed range; "
               "see the table for the safe share of each.</p>")
    return f"""<!DOCTYPE html>
{HTML_MARKER}
<html><head><meta charset="utf-8"><title>Backlash design: {html.escape(str(a.get('system', '')))}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto;font-size:14px}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:2px 8px;text-align:left}}
.ok{{color:#1a6b1a}}.bad{{color:#a01010}}img{{max-width:100%}}</style></head><body>
<h1>Backlash design chart: {html.escape(str(a.get('system', '')))}</h1>
<p>{html.escape(lines[0])}.<br>{html.escape(lines[1])} (K_vmax {a['kv_limit']:.4g} is a peak mesh force of
{a['kv_limit_newton']:.4g} N on the reference mesh).</p>
{verdict}
<img src="data:image/png;base64,{png}" alt="design chart">
<table><tr><th>half backlash (&micro;m)</th><th>safe share</th><th>safe speeds</th><th>first unsafe point</th></tr>
{rows}</table>
<p>Safe: on every mesh and every sweep direction ({html.escape(str(a.get('direction', '')))}), no back-flank
impact (impact state I &lt; 2), regular motion (periodic with at most 8 forcing periods) and K_vmax below the
limit. Computed with geardyn {html.escape(str(a.get('geardyn_version', '')))} (geardyn design; docs/design.md).</p>
</body></html>
"""


def summary_pdf_figure(ds):
    """A one-page (A4 portrait) matplotlib figure: the chart, the recommendation, the table.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.backlash_design` result.

    Returns
    -------
    matplotlib.figure.Figure
        The page.
    """
    import matplotlib.image as mpimg
    from matplotlib.figure import Figure

    from geardyn.sweeps.design import design_summary

    fig = Figure(figsize=(8.27, 11.69))
    lines = design_summary(ds)
    fig.text(0.06, 0.965, f"Backlash design chart: {ds.attrs.get('system', '')}", fontsize=15, weight="bold",
             va="top")
    fig.text(0.06, 0.935, "\n".join(lines[:3]), fontsize=8.5, va="top", wrap=True)
    img = mpimg.imread(_io.BytesIO(_chart_png(ds)), format="png")
    ax = fig.add_axes((0.04, 0.5, 0.92, 0.38))
    ax.imshow(img)
    ax.set_axis_off()
    rows = _table_rows(ds)
    tab = fig.add_axes((0.06, 0.06, 0.88, 0.4))
    tab.set_axis_off()
    shown = rows[:30]
    table = tab.table(cellText=[list(r) for r in shown] or [["", "", "", ""]],
                      colLabels=["half backlash (um)", "safe share", "safe speeds", "first unsafe point"],
                      loc="upper left", cellLoc="left", colWidths=[0.16, 0.12, 0.32, 0.40])
    table.auto_set_font_size(False)
    table.set_fontsize(7.5)
    if len(rows) > len(shown):
        tab.text(0, 0, f"... {len(rows) - len(shown)} more backlash values in the dataset", fontsize=7.5)
    fig.text(0.06, 0.03, "Safe: no back-flank impact, regular motion and K_vmax below the limit on every mesh "
             "and sweep direction. geardyn design (docs/design.md).", fontsize=7)
    return fig


def write_summary(ds, path, *, overwrite: bool = False, field: str = "--summary") -> Path:
    """Write the one-page summary: ``.html`` (self-contained) or ``.pdf``.

    Parameters
    ----------
    ds : xarray.Dataset
        A :func:`geardyn.backlash_design` result.
    path : path
        Target, ``.html`` or ``.pdf``.
    overwrite : bool
        Replace an existing summary geardyn wrote (never someone else's file).
    field : str
        Option named in errors.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    GeardynInputError
        Another suffix, or a path geardyn must not write (geardyn.io rules).
    """
    from geardyn.io import _check_replace, check_output, save_figure, write_text

    p = Path(path)
    if p.suffix.lower() not in (".html", ".pdf"):
        raise GeardynInputError(field, str(path), "file suffix must be .html or .pdf")
    if p.suffix.lower() == ".pdf":
        check_output(p, field, "figure", overwrite=True)
        _check_replace(p, field, overwrite)
        save_figure(summary_pdf_figure(ds), p, overwrite=True, field=field)
        return p
    check_output(p, field, "html", overwrite=True)
    _check_replace(p, field, overwrite)
    write_text(summary_html(ds), p)
    return p
