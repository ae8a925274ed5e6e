"""Tables of a system's physical and dimensionless parameters, with units.

Used by `geardyn info` and stored as attributes of every result dataset.
"""

from __future__ import annotations

import math

import numpy as np

from geardyn.model.dimensionless import DimensionlessSystem


def physical_rows(system: DimensionlessSystem) -> list[tuple[str, float, str, str]]:
    """(name, value, unit, description) of every physical input."""
    t = system.train
    rows = [("nominal_length", t.nominal_length, "m", "b_c, nominal length of the scaling")]
    for g in t.gears:
        p = f"gear{g.name}_"
        rows += [(p + "mass", g.mass, "kg", f"mass M{g.name}"),
                 (p + "inertia", g.inertia, "kg m^2", f"moment of inertia I{g.name}"),
                 (p + "base_radius", g.base_radius, "m", f"base radius Rb{g.name}"),
                 (p + "torque", g.signed_torque, "N m", f"applied torque ({g.role})")]
        if not g.bearing.rigid:
            b = g.bearing
            rows += [(p + "bearing_stiffness_x", b.stiffness_x, "N/m", "support stiffness K_x"),
                     (p + "bearing_stiffness_y", b.stiffness_y, "N/m", "support stiffness K_y"),
                     (p + "bearing_damping_x", b.damping_x, "N s/m", "support damping C_x"),
                     (p + "bearing_damping_y", b.damping_y, "N s/m", "support damping C_y"),
                     (p + "bearing_clearance", b.clearance, "m", "half radial clearance B_i")]
    for m in t.meshes:
        p = f"mesh{m.name}_"
        nx, ny, r = m.projection
        rows += [(p + "mean_stiffness", m.mean_stiffness, "N/m", "mean mesh stiffness Km"),
                 (p + "stiffness_variation", m.stiffness_variation, "1", "relative stiffness variation Ka"),
                 (p + "damping_ratio", m.damping_ratio, "1", "mesh damping ratio C_m"),
                 (p + "damping", t.mesh_damping(m), "N s/m", "mesh damping C = 2 C_m sqrt(Km M)"),
                 (p + "equivalent_mass", t.equivalent_mass(m), "kg", "equivalent mass M_1j"),
                 (p + "backlash", m.backlash, "m", "half backlash B"),
                 (p + "te_amplitude", m.te_amplitude, "m", "transmission-error amplitude E"),
                 (p + "phase", m.phase, "rad", "phase psi"),
                 (p + "projection_nx", nx, "1", "line-of-action projection nx"),
                 (p + "projection_ny", ny, "1", "line-of-action projection ny"),
                 (p + "projection_r", r, "1", "rotational factor r")]
        for series, unit, what in ((m.stiffness_series, "1", "relative stiffness"), (m.te_series, "m", "TE")):
            if len(series) < 2 and series[0][1] == 0.0:
                continue
            tag = "stiffness" if unit == "1" else "te"
            for h, (amplitude, phase) in enumerate(series, start=1):
                rows += [(p + f"{tag}_h{h}_amplitude", amplitude, unit, f"{what} harmonic {h}: amplitude"),
                         (p + f"{tag}_h{h}_phase", phase, "rad", f"{what} harmonic {h}: phase")]
    return rows


def harmonic_rows(system: DimensionlessSystem) -> list[tuple[str, int, float, float, float, float]]:
    """(mesh, h, eps_h, phi_k_h, e_h in um, phi_e_h) of every mesh's excitation series.

    The current dimensionless amplitudes and phases (eps_h relative to k_m, e_h turned
    back into micrometres through b_c); one row per harmonic up to the system's counts.
    """
    n_k, n_e = system.harmonics
    um = system.nominal_length * 1e6
    rows = []
    for m in system.train.meshes:
        k, e = system.stiffness_series(m.key), system.te_series(m.key)
        for h in range(1, max(n_k, n_e) + 1):
            ka, kp = k[h - 1] if h <= n_k else (float("nan"), float("nan"))
            ea, ep = e[h - 1] if h <= n_e else (float("nan"), float("nan"))
            rows.append((m.name, h, ka, kp, ea * um, ep))
    return rows


def dimensionless_rows(system: DimensionlessSystem) -> list[tuple[str, float, str, str]]:
    info = system._info
    return [(name, value, info[name].unit, info[name].description) for name, value in system.params.items()]


def derived_rows(system: DimensionlessSystem) -> list[tuple[str, float, str, str]]:
    rows = [(k, v, "1", "Eq. 11 coefficient (derived)") for k, v in system.derived().items()]
    rows += [(k, v, "1", "mass ratio (derived)") for k, v in system.mass_ratios().items()]
    return rows


def scaling_rows(system: DimensionlessSystem) -> list[tuple[str, float, str, str]]:
    wn = system.omega_n
    return [("omega_n", wn, "rad/s", "sqrt(Km / M_ref), time scale"),
            ("f_n", wn / (2 * math.pi), "Hz", "omega_n / 2 pi"),
            ("reference_mass", system.reference_mass, "kg", f"equivalent mass of mesh {system.train.reference_mesh}")]


def dataset_attrs(system: DimensionlessSystem) -> dict:
    """Flat attributes for a NetCDF/Zarr dataset: every parameter with its unit."""
    from geardyn import __version__

    attrs: dict = {"system": system.name, "geardyn_version": __version__,
                   "description": system.train.description,
                   "assumptions": "\n".join(system.train.assumptions)}
    for prefix, rows in (("phys_", physical_rows(system)), ("param_", dimensionless_rows(system)),
                         ("derived_", derived_rows(system)), ("scale_", scaling_rows(system))):
        for name, value, unit, _ in rows:
            attrs[prefix + name] = float(value)
            attrs[prefix + name + "_units"] = unit
    return attrs


def engineering_units(system: DimensionlessSystem) -> dict[str, float]:
    """Factors from dimensionless to engineering units (reference mesh).

    mesh_hz_per_omega: mesh frequency in Hz for omega = 1; input_rpm_per_omega: speed of
    the reference mesh's first gear in rpm for omega = 1 (needs its tooth number);
    um_per_x: micrometres per unit of x; newton_per_kv: mesh force per unit of K_v.
    """
    t = system.train
    ref = t.mesh(t.reference_mesh)
    pinion = t.gear(ref.gear_a)
    hz = system.omega_n / (2 * math.pi)
    return {"mesh_hz_per_omega": hz,
            "input_rpm_per_omega": hz * 60.0 / pinion.teeth if pinion.teeth else float("nan"),
            "um_per_x": system.nominal_length * 1e6,
            "newton_per_kv": ref.mean_stiffness * system.nominal_length}
