"""`geardyn info`: physical and dimensionless parameters, frequencies, static loads."""

from __future__ import annotations

import numpy as np
import typer
from rich.table import Table

from geardyn.cli.common import (BACKLASH_HELP, GEAR_HELP, RPM_HELP, SET_HELP, SYSTEM_HELP, TORQUE_HELP, VARIANT_HELP, app, console,
                                load_point)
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
         set_: list[str] = typer.Option(None, "--set", help=SET_HELP),
         rpm: float = typer.Option(None, "--rpm", help=RPM_HELP),
         gear: str = typer.Option(None, "--gear", help=GEAR_HELP),
         torque: float = typer.Option(None, "--torque", help=TORQUE_HELP),
         backlash_um: float = typer.Option(None, "--backlash-um", help=BACKLASH_HELP)):
    """Print the physical and dimensionless parameters, natural frequencies, static loads,
    and the engineering units (mesh frequency per 1000 rpm, the operating point in rpm, N m, um)."""
    s = load_point(system, set_, variant=variant, rpm=rpm, gear=gear, torque=torque, backlash_um=backlash_um)
    t = s.train
    console.print(f"[bold]{s.name}[/bold]: {t.description}")
    console.print(_table("Physical parameters (SI)", physical_rows(s)))
    console.print(_table("Scaling", scaling_rows(s)))
    console.print(_table("Dimensionless parameters (overridable with --set)", dimensionless_rows(s)))
    console.print(_table("Derived coefficients (Eq. 11)", derived_rows(s)))
    console.print(_speed_table(s))
    from geardyn.units import _gear, mesh_hz_per_1000rpm

    first = _gear(s, None)
    hz = mesh_hz_per_1000rpm(s, first.name)
    if hz == hz:
        console.print(f"Mesh frequency per 1000 rpm of gear {first.name}: {hz:.6g} Hz "
                      f"(omega = {hz * 2 * np.pi / s.omega_n:.6g})", highlight=False)
    console.print(_point_table(s))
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


def _speed_table(s):
    """Per gear: teeth, mesh frequency per 1000 rpm, omega per 1000 rpm, speed at the system's omega."""
    import math

    from geardyn.units import mesh_hz_per_1000rpm, omega_per_rpm, rpm_from_omega, tooth_numbers

    teeth = tooth_numbers(s)
    table = Table(title=f"Speeds (omega = {s['omega']:.6g} is a mesh frequency of "
                        f"{s['omega'] * s.omega_n / (2 * math.pi):.6g} Hz)", title_justify="left")
    for col in ("gear", "teeth", "mesh Hz per 1000 rpm", "omega per 1000 rpm", "rpm at omega"):
        table.add_column(col)
    for g in s.train.gears:
        z = teeth[g.name]
        if not math.isfinite(z):
            table.add_row(g.name, "-", "-", "-", "- (no tooth numbers in the file)")
            continue
        table.add_row(g.name, f"{z:.6g}" + ("" if g.teeth else " (from Rb)"), f"{mesh_hz_per_1000rpm(s, g.name):.6g}",
                      f"{1000 * omega_per_rpm(s, g.name):.6g}", f"{rpm_from_omega(s, s['omega'], g.name):.6g}")
    return table


def _point_table(s):
    """The operating point in engineering units: torques (N m) and backlash (um)."""
    from geardyn.units import backlash_um_from_b, torque_nm

    table = Table(title="Operating point in engineering units", title_justify="left")
    for col in ("quantity", "value", "unit", "parameter"):
        table.add_column(col)
    for g in s.train.gears:
        table.add_row(f"torque of gear {g.name} ({g.role})", f"{torque_nm(s, g.name):.6g}", "N m",
                      f"f_m{g.name} = {s[f'f_m{g.name}']:.6g}")
    for m in s.train.meshes:
        b = s[f"b_n{m.key}"]
        table.add_row(f"half backlash of mesh {m.name}", f"{backlash_um_from_b(s, b):.6g}", "um", f"b_n{m.key} = {b:.6g}")
    return table
