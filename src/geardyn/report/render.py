"""report.md and report.html: figures beside the paper's captions, the claims table."""

from __future__ import annotations

import html
from pathlib import Path

from geardyn.report import claims as claims_module
from geardyn.report.figures import CAPTIONS


def verdict_rules() -> str:
    """The rules of the claims' judges, rendered from their declared data."""
    return claims_module.verdict_rules()


#: a grazing shift smaller than this is within the bisection and settling accuracy
SENSITIVITY_RESOLUTION = 1e-3


def sensitivity_sentences(rows: list[dict], resolution: float = SENSITIVITY_RESOLUTION) -> list[str]:
    """The findings of the sensitivity table, computed from it (one sentence each).

    Examples
    --------
    >>> rows = [{"variant": "preset", "first_grazing": 0.43, "shift": 0.0},
    ...         {"variant": "inertia x2", "first_grazing": 0.55, "shift": 0.12},
    ...         {"variant": "phase psi_0 = pi/2", "first_grazing": 0.4301, "shift": 1e-4}]
    >>> print(sensitivity_sentences(rows)[0])
    The largest shift of the first grazing is +0.12 (inertia x2); 1 of 2 variants move it by more than 0.001.
    """
    variants = [r for r in rows if r["variant"] != "preset" and r["shift"] == r["shift"]]
    out = []
    if variants:
        big = max(variants, key=lambda r: abs(r["shift"]))
        moved = sum(abs(r["shift"]) > resolution for r in variants)
        out.append(f"The largest shift of the first grazing is {big['shift']:+.3g} ({big['variant']}); {moved} of "
                   f"{len(variants)} variants move it by more than {resolution:g}.")
    phase = next((r for r in variants if r["variant"].startswith("phase")), None)
    if phase is not None:
        if abs(phase["shift"]) <= resolution:
            out.append(f"A common phase psi_0 of stiffness and transmission error is a pure shift of time, so it "
                       f"cannot move any attractor; the table shows it does not (shift {phase['shift']:+.2g}, within "
                       f"{resolution:g}).")
        else:
            out.append(f"A common phase psi_0 of stiffness and transmission error is a pure shift of time, so it "
                       f"cannot move any attractor; yet the table shows a shift of {phase['shift']:+.4f}, more than "
                       f"{resolution:g}: a settling or continuation effect of this resolution, not physics.")
    return out


def _claims_md(rows_default, rows_cal):
    head = "| # | section | the paper says | geardyn computes (default) | verdict |"
    sep = "|---|---|---|---|---|"
    if rows_cal:
        head += " geardyn computes (calibrated) | verdict (calibrated) |"
        sep += "---|---|"
    lines = [head, sep]
    for i, row in enumerate(rows_default):
        cells = [str(i + 1), row["section"], row["statement"], row["computed"], f"**{row['verdict']}**"]
        if rows_cal:
            cal = rows_cal[i]
            cells += [cal["computed"], f"**{cal['verdict']}**"]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    return "\n".join(lines)


def _tally(rows):
    counts = {}
    for r in rows:
        key = "reproduced with a shift" if r["verdict"].startswith("reproduced with") else r["verdict"]
        counts[key] = counts.get(key, 0) + 1
    return ", ".join(f"{v} {k}" for k, v in sorted(counts.items()))


def write_report(out: Path, meta: dict, figures: dict[str, str], rows_default, rows_cal, sensitivity_rows,
                 calibration: dict | None, datasets: dict[str, Path], models=None,
                 models_resolution: str = "") -> tuple[Path, Path]:
    md = [f"# geardyn reproduce: {meta['system']}", "",
          f"Resolution **{meta['resolution']}**; geardyn {meta['version']}; run {meta['date']}; "
          f"{meta['elapsed']:.0f} s on {meta['cores']} cores.", "",
          "Every number below is computed by this run; nothing is typed in. The verdict rules are stated at the end.", "",
          "## Claims", "", f"Default preset: {_tally(rows_default)}." +
          (f" Calibrated: {_tally(rows_cal)}." if rows_cal else ""), "", _claims_md(rows_default, rows_cal), ""]
    model_lines = []
    if models:
        from geardyn.report.models import models_md

        model_lines = models_md(models, models_resolution)
    md += model_lines
    md += ["## Unknown parameters: sensitivity of the first grazing of mesh 12", "",
           "The paper does not give masses, inertias, the output-torque split or the phase "
           "(MODEL_NOTES.md section 3). One change at a time:", "",
           "| variant | assumption | first grazing omega | shift | input speed (rpm) | mesh frequency (Hz) |",
           "|---|---|---|---|---|---|"]
    for r in sensitivity_rows:
        md.append(f"| {r['variant']} | {r['assumption']} | {r['first_grazing']:.4f} | {r['shift']:+.4f} | "
                  f"{r['first_grazing'] * meta['rpm_per_omega']:.0f} | {r['first_grazing'] * meta['hz_per_omega']:.0f} |")
    md.append("")
    md += sensitivity_sentences(sensitivity_rows)
    md.append("")
    if calibration:
        md += ["## Calibration", "", calibration["text"], ""]
    md += ["## Figures", ""]
    for name, path in figures.items():
        md += [f"### {name}", "", f"*Paper:* {CAPTIONS.get(name.split('/')[-1], '')}", "", f"![{name}]({path})", ""]
    md += ["## Data", "", "Datasets behind the figures (NetCDF, xarray-readable, with units in attributes):", ""]
    md += [f"- `{p.relative_to(out)}`" for p in datasets.values()]
    md += ["", "## Verdict rules", "", verdict_rules(), "", "## Engineering units", "",
           f"omega = 1 is {meta['hz_per_omega']:.1f} Hz mesh frequency and {meta['rpm_per_omega']:.0f} rpm of the input "
           f"shaft; x = 1 is {meta['um_per_x']:.1f} um; K_v = 1 is {meta['newton_per_kv']:.0f} N of mesh force.", ""]
    from geardyn.io import write_text   # atomic: temporary name, then rename

    md_path = write_text("\n".join(md), out / "report.md")
    html_path = write_text(_html(meta, figures, rows_default, rows_cal, sensitivity_rows, calibration, datasets, out,
                                 model_lines), out / "report.html")
    return md_path, html_path


def _md_html(lines: list[str]) -> str:
    """The few Markdown forms of the models section (headings, one table, paragraphs, items) as HTML."""
    e = html.escape
    out, table, items = [], [], []

    def inline(text):
        parts = e(text).split("**")
        return "".join(f"<b>{p}</b>" if k % 2 else p for k, p in enumerate(parts))

    def flush():
        if table:
            head, *body = [r for r in table if not set(r.replace("|", "").strip()) <= {"-"}]
            cells = lambda r, tag: "".join(f"<{tag}>{inline(c.strip())}</{tag}>" for c in r.strip().strip("|").split("|"))
            out.append("<table><tr>" + cells(head, "th") + "</tr>" + "".join(f"<tr>{cells(r, 'td')}</tr>" for r in body)
                       + "</table>")
            table.clear()
        if items:
            out.append("<ul>" + "".join(f"<li>{inline(i)}</li>" for i in items) + "</ul>")
            items.clear()

    for line in lines:
        if line.startswith("|"):
            table.append(line)
            continue
        if line.startswith("- "):
            items.append(line[2:])
            continue
        flush()
        if line.startswith("### "):
            out.append(f"<h3>{inline(line[4:])}</h3>")
        elif line.startswith("## "):
            out.append(f"<h2>{inline(line[3:])}</h2>")
        elif line.strip():
            out.append(f"<p>{inline(line)}</p>")
    flush()
    return "".join(out)


def _html(meta, figures, rows_default, rows_cal, sensitivity_rows, calibration, datasets, out, model_lines=()) -> str:
    e = html.escape
    style = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;line-height:1.4}"
             "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #ccc;padding:4px 6px;vertical-align:top}"
             ".fig{display:flex;gap:1em;align-items:flex-start;margin-bottom:2em}.fig img{max-width:70%}"
             ".reproduced{color:#060}.shift{color:#a60}.not{color:#b00}")

    def verdict_cell(v):
        cls = "reproduced" if v == "reproduced" else ("shift" if v.startswith("reproduced") or v.startswith("partly") else "not")
        return f'<td class="{cls}"><b>{e(v)}</b></td>'

    rows = []
    for i, r in enumerate(rows_default):
        cells = f"<td>{i + 1}</td><td>{e(r['section'])}</td><td>{e(r['statement'])}</td><td>{e(r['computed'])}</td>" + \
                verdict_cell(r["verdict"])
        if rows_cal:
            c = rows_cal[i]
            cells += f"<td>{e(c['computed'])}</td>" + verdict_cell(c["verdict"])
        rows.append(f"<tr>{cells}</tr>")
    head = "<tr><th>#</th><th>section</th><th>the paper says</th><th>geardyn (default)</th><th>verdict</th>" + \
           ("<th>geardyn (calibrated)</th><th>verdict</th>" if rows_cal else "") + "</tr>"
    sens = "".join(f"<tr><td>{e(r['variant'])}</td><td>{e(r['assumption'])}</td><td>{r['first_grazing']:.4f}</td>"
                   f"<td>{r['shift']:+.4f}</td><td>{r['first_grazing'] * meta['rpm_per_omega']:.0f}</td>"
                   f"<td>{r['first_grazing'] * meta['hz_per_omega']:.0f}</td></tr>"
                   for r in sensitivity_rows)
    figs = "".join(f'<div class="fig"><img src="{e(p)}" alt="{e(n)}"><div><h3>{e(n)}</h3>'
                   f"<p><i>Paper:</i> {e(CAPTIONS.get(n.split('/')[-1], ''))}</p></div></div>" for n, p in figures.items())
    data = "".join(f"<li><code>{e(str(p.relative_to(out)))}</code></li>" for p in datasets.values())
    cal = f"<h2>Calibration</h2><p>{e(calibration['text'])}</p>" if calibration else ""
    return (f"<!doctype html><html><head><meta charset='utf-8'><title>geardyn reproduce</title><style>{style}</style>"
            f"</head><body><h1>geardyn reproduce: {e(meta['system'])}</h1><p>Resolution <b>{e(meta['resolution'])}</b>; "
            f"geardyn {e(meta['version'])}; {meta['elapsed']:.0f} s on {meta['cores']} cores.</p>"
            f"<h2>Claims</h2><p>Default: {e(_tally(rows_default))}" + (f"; calibrated: {e(_tally(rows_cal))}" if rows_cal else "") +
            f"</p><table>{head}{''.join(rows)}</table>" + _md_html(list(model_lines)) +
            f"<h2>Sensitivity of the first grazing of mesh 12</h2><table><tr><th>variant</th><th>assumption</th>"
            f"<th>first grazing omega</th><th>shift</th><th>rpm</th><th>Hz</th></tr>{sens}</table>"
            + "".join(f"<p>{e(t)}</p>" for t in sensitivity_sentences(sensitivity_rows)) + f"{cal}"
            f"<h2>Figures</h2>{figs}<h2>Data</h2><ul>{data}</ul><h2>Verdict rules</h2><pre>{e(verdict_rules())}</pre>"
            f"<h2>Engineering units</h2><p>omega = 1 is {meta['hz_per_omega']:.1f} Hz mesh frequency and "
            f"{meta['rpm_per_omega']:.0f} rpm input; x = 1 is {meta['um_per_x']:.1f} um; K_v = 1 is "
            f"{meta['newton_per_kv']:.0f} N.</p></body></html>")
