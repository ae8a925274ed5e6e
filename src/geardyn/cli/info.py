"""`geardyn info`: physical and dimensionless parameters, frequencies, static loads."""

from __future__ import annotations

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import SET_HELP, SYSTEM_HELP, VARIANT_HELP, app, console, load_system
from geardyn.model.describe import (derived_rows, dimensionless_rows, engineering_units, harmonic_rows,
                                    physical_rows, scaling_rows)


def _table(title, rows, fmt="{:.6g}"):
    table = Table(title=title, title_justify="left")
    for col in ("name", "value", "unit", "meaning"):
        table.add_column(col)
    for name, value, unit, meaning in rows:
        table.add_row(name, fmt.format(value), unit, meaning)
    return table


@app.command()
def info(system: str = typer.Argument("locomotive", help=SYSTEM_HELP),
         variant: str = typer.Option(None, "--variant", help=VARIANT_HELP),
         set_: list[str] = typer.Option(None, "--set", help=SET_HELP)):
    """Print the physical and dimensionless parameters, natural frequencies, static loads."""
    s = load_system(system, set_, variant=variant)
    t = s.train
    console.print(f"[bold]{s.name}[/bold]: {t.description}")
    console.print(_table("Physical parameters (SI)", physical_rows(s)))
    console.print(_table("Scaling", scaling_rows(s)))
    console.print(_table("Dimensionless parameters (overridable with --set)", dimensionless_rows(s)))
    console.print(_table("Derived coefficients (Eq. 11)", derived_rows(s)))
    n_k, n_e = s.harmonics
    table = Table(title=f"Mesh excitation: k/k_m = 1 + sum eps_h cos(h theta + phi_k,h) ({n_k} harmonic"
                        f"{'s' if n_k > 1 else ''}), e = sum e_h cos(h theta + phi_e,h) ({n_e}), "
                        "theta = omega tau + psi", title_justify="left")
    for col in ("mesh", "h", "eps_h", "phi_k,h (deg)", "e_h (um)", "phi_e,h (deg)"):
        table.add_column(col)
    for mesh, h, ka, kp, ea, ep in harmonic_rows(s):
        table.add_row(mesh, str(h), *(("-" if np.isnan(v) else f"{v:.5g}") for v in
                                      (ka, np.degrees(kp), ea, np.degrees(ep))))
    console.print(table)
    for m in t.meshes:
        for what, source in (("stiffness", m.stiffness_source), ("transmission error", m.te_source)):
            if source:
                console.print(f"  mesh {m.name} {what}: {source}", highlight=False)
    freqs = s.natural_frequencies()
    units = engineering_units(s)
    table = Table(title="Natural frequencies of the linearised system (rigid rotation removed)", title_justify="left")
    for col in ("mode", "omega (dimensionless)", "Hz"):
        table.add_column(col)
    for i, w in enumerate(freqs):
        table.add_row(str(i + 1), f"{w:.5g}", f"{w * units['mesh_hz_per_omega']:.5g}")
    console.print(table)
    loads = s.static_mesh_loads()
    table = Table(title="Static mesh loads", title_justify="left")
    for col in ("mesh", "K_v static", "force (N)", "drive flank"):
        table.add_column(col)
    for m, kv, sign in zip(t.meshes, loads, s.mesh_sign()):
        table.add_row(m.name, f"{kv:.5g}", f"{kv * m.mean_stiffness * t.nominal_length:.5g}",
                      "x = +b" if sign > 0 else "x = -b")
    console.print(table)
    terms = t.torque_vector() * t.rigid_rotation()
    parts = " ".join(f"{'+' if v >= 0 else '-'} {abs(v):.6g}" for v in terms if v != 0)
    console.print(f"Torque balance along the rigid rotation, sum T_i/Rb_i: {parts} = {terms.sum():.3g} N")
    if t.assumptions:
        console.print("[bold]Assumptions[/bold]")
        for a in t.assumptions:
            console.print(f"  - {a}", highlight=False)
