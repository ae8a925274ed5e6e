"""Model variants: hypotheses about which equations and parameters produced the paper's figures.

geardyn's model is derived from the physics (Eqs. 1-8, virtual work; MODEL_NOTES.md).
The paper's figures do not follow from it with the preset's values (issue 13), so the
possible explanations are declared here as *variants*, each an explicit, documented
option that is never the default:

structural (a transformation of the compiled arrays, see :func:`eq11_compiled`)
    ``eq11-as-printed``  the paper's Eq. 11 exactly as printed, a **transcription**
                         (signs, cross-mesh coefficients ``kn3``, ``kn4``, ``a2`` in the
                         x14 row, the transmission-error signs), used only to test
                         whether the figures came from the printed equations;
    ``eq11-sign-fixed``  the same with the one internal sign misprint corrected: the
                         damping of mesh 12 in the x12 row carries the sign of its
                         stiffness (they are one force, Eq. 7).

physical (a transformation of the gear train, compiled as usual)
    ``eq5-mesh14``          mesh 14 projected as Eq. 5 prints it, ``(-sin a, -cos a, -cos a)``;
    ``paper-mass-identity`` ``I = M Rb^2`` for every gear, the identity behind the paper's
                            ``M1j = M1 Mj / (M1 + Mj)``.

Variants combine with ``+`` (``"eq11-sign-fixed+paper-mass-identity"``); at most one
``eq11-*`` and not together with ``eq5-mesh14`` (the transcription prints its own mesh-14
coefficients).

The unknowns the paper does not give are bounded parameters (:data:`UNKNOWNS`,
:func:`with_unknowns`): a factor on every translating mass and on every rotating inertia
(all gears, and per gear), the load shares of the output gears, and the reading of
Table 1's bearing damping (``xi``: ``xi_ix = 0.1`` as the symbol of Eq. 11 says;
``zeta``: a damping ratio ``C = 2 zeta sqrt(K M)``; ``stored``: the file's N s/m).

Every structural variant is expressed in the tables the kernels already take
(``compiled.CompiledSystem``): the generated code path is unchanged. The one term of the
printed rows the mesh tables cannot hold, a mesh damping whose sign differs from its
stiffness in one row, is carried by a force-free *damping row*: an extra bearing entry on
the mesh coordinate with stiffness 0, gap 0 and unit damping, whose weights are the
difference (see :func:`eq11_compiled`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from geardyn.errors import GeardynInputError, require_finite
from geardyn.model.compiled import CompiledSystem, Layout, sparse_rows

#: name -> one-line description (the documented choices of ``--variant`` and the file key ``variant``)
VARIANTS = {
    "eq11-as-printed": "the paper's Eq. 11 as printed (a transcription: its signs, kn3/kn4 cross couplings, a2 in "
                       "the x14 row, its transmission-error signs); for comparison only",
    "eq11-sign-fixed": "Eq. 11 as printed with the x12-row damping sign of mesh 12 corrected",
    "eq5-mesh14": "mesh 14 projected as Eq. 5 prints it, (-sin a, -cos a, -cos a)",
    "paper-mass-identity": "I = M Rb^2 for every gear (the identity behind M1j = M1 Mj / (M1 + Mj))",
}
STRUCTURAL = ("eq11-as-printed", "eq11-sign-fixed")

#: the corrections that turn the printed Eq. 11 into the derived reduced form (under I = M Rb^2)
CORRECTIONS = {
    "x12-damping-sign": "x12 row: mesh-12 damping -2 a2^2 xi_n2 x12' -> +2 a2^2 xi_n2 x12' (the sign of its stiffness)",
    "cross-couplings": "mesh rows: cross-mesh kn_k, xi_nk -> k_k1 = kn_k M1k/M1, xi_k1 = xi_nk M1k/M1",
    "x14-row-a1": "x14 row: a2 (x1'' - x4'') -> a1 (x1'' - x4'')",
    "x14-row-projection": "x14 row: the x-acceleration term with the sign of the force equations (Eq. 6), "
                          "-a1 (x1'' - x4'')",
    "x14-row-13-sign": "x14 row: the mesh-13 coupling -a2^2 kn3 f(x13) - 2 a2^2 xi_n3 x13' with sign +",
    "te-signs": "x12 and x14 rows: the transmission-error term +e_mj omega^2 cos(omega tau + psi) "
                "(Eq. 11 prints -e_m2 and -e_m4)",
}
#: the corrections each structural variant applies
VARIANT_CORRECTIONS = {"eq11-as-printed": (), "eq11-sign-fixed": ("x12-damping-sign",)}


def parse_variant(spec) -> tuple[str, ...]:
    """The variant names of a specification (``None``, ``""``, ``"a+b"`` or a sequence).

    Parameters
    ----------
    spec : None, str or sequence of str
        ``"derived"``, ``""`` and ``None`` mean no variant.

    Returns
    -------
    tuple of str
        Names in a canonical order (physical variants first, then the structural one).

    Raises
    ------
    GeardynInputError
        For an unknown name, two ``eq11-*`` variants, or ``eq5-mesh14`` with ``eq11-*``.

    Examples
    --------
    >>> parse_variant("eq11-sign-fixed+paper-mass-identity")
    ('paper-mass-identity', 'eq11-sign-fixed')
    >>> parse_variant(None)
    ()
    """
    if spec is None:
        return ()
    if isinstance(spec, str):
        parts = [p.strip() for p in spec.split("+") if p.strip()]
    elif isinstance(spec, (list, tuple)):
        parts = [str(p).strip() for p in spec]
    else:
        raise GeardynInputError("variant", spec, "must be a variant name or names joined by '+'")
    parts = [p for p in parts if p != "derived"]
    for p in parts:
        if p not in VARIANTS:
            raise GeardynInputError("variant", p, f"unknown; choose from derived, {', '.join(VARIANTS)} "
                                    "(combine with '+')")
    if len(set(parts)) != len(parts):
        raise GeardynInputError("variant", spec, "names a variant twice")
    structural = [p for p in parts if p in STRUCTURAL]
    if len(structural) > 1:
        raise GeardynInputError("variant", spec, "at most one of eq11-as-printed, eq11-sign-fixed")
    if structural and "eq5-mesh14" in parts:
        raise GeardynInputError("variant", spec, "eq5-mesh14 cannot be combined with eq11-* (the transcription "
                                "prints its own mesh-14 coefficients)")
    order = [p for p in VARIANTS if p in parts and p not in STRUCTURAL] + structural
    return tuple(order)


def variant_label(names: tuple[str, ...]) -> str:
    """``"derived"`` or the names joined by ``+``."""
    return "+".join(names) if names else "derived"


# --------------------------------------------------------------------------- physical variants
def transform_train(train, names: tuple[str, ...]):
    """The gear train with the physical variants of `names` applied (structural ones ignored)."""
    if "eq5-mesh14" in names:
        meshes = []
        for m in train.meshes:
            if m.name == "14":
                nx, ny, r = m.projection
                m = dataclasses.replace(m, projection=(-nx, ny, r))
            meshes.append(m)
        if not any(m.name == "14" for m in train.meshes):
            raise GeardynInputError("variant", "eq5-mesh14", "needs a mesh named 14 (the locomotive layout)")
        train = dataclasses.replace(train, meshes=tuple(meshes))
    if "paper-mass-identity" in names:
        gears = tuple(dataclasses.replace(g, inertia=g.mass * g.base_radius**2) for g in train.gears)
        train = dataclasses.replace(train, gears=gears)
    return train


# --------------------------------------------------------------------------- the unknowns
@dataclass(frozen=True)
class Unknown:
    """One quantity the paper does not give, as a bounded parameter of the search."""

    name: str
    description: str
    low: float
    high: float
    log: bool = True
    choices: tuple = ()


def unknowns_of(system) -> dict[str, Unknown]:
    """The declared box of unknowns for a system (names depend on its gears).

    Parameters
    ----------
    system : DimensionlessSystem

    Returns
    -------
    dict
        name -> :class:`Unknown`: ``mass``, ``inertia`` (all gears), ``mass_<g>``,
        ``inertia_<g>`` (one gear, on top of the common factor), ``share_<g>`` for every
        output gear but the last (which takes the rest of the input line force), and the
        discrete ``bearing_damping`` reading.

    Examples
    --------
    >>> import geardyn
    >>> sorted(unknowns_of(geardyn.load("locomotive")))[:4]
    ['bearing_damping', 'inertia', 'inertia_1', 'inertia_2']
    """
    train = system.train
    out = {"mass": Unknown("mass", "factor on every translating mass (shafts, bearings, housings)", 0.5, 4.0),
           "inertia": Unknown("inertia", "factor on every rotating inertia (rotor, couplings, wheelset)", 0.5, 8.0)}
    for g in train.gears:
        out[f"mass_{g.name}"] = Unknown(f"mass_{g.name}", f"factor on the translating mass of gear {g.name}", 0.5, 4.0)
        out[f"inertia_{g.name}"] = Unknown(f"inertia_{g.name}", f"factor on the rotating inertia of gear {g.name}",
                                           0.5, 8.0)
    outputs = [g for g in train.gears if g.role == "output"]
    for g in outputs[:-1]:
        out[f"share_{g.name}"] = Unknown(f"share_{g.name}", f"share of the input line force T1/Rb1 taken by gear "
                                         f"{g.name} (gear {outputs[-1].name} takes the rest)", 0.02, 0.9, log=False)
    if any(not g.bearing.rigid for g in train.gears):
        out["bearing_damping"] = Unknown("bearing_damping", "reading of Table 1's support damping 0.1: xi (xi_ix of "
                                         "Eq. 11), zeta (C = 2 zeta sqrt(K M)) or stored (the file's N s/m)",
                                         0, 0, choices=("xi", "zeta", "stored"))
    return out


def with_unknowns(system, **values):
    """A copy of `system` with some unknowns set (factors on the file's masses and inertias).

    Parameters
    ----------
    system : DimensionlessSystem
    **values
        Names of :func:`unknowns_of`. Factors multiply the file's values; ``mass`` and
        ``mass_<g>`` multiply together. Shares are fractions of the input line force;
        the last output gear takes the rest (which must stay positive). Clearances,
        transmission error, stiffness variation, phases and frequency are kept.

    Returns
    -------
    DimensionlessSystem
        Built from the changed gear train, with the same variant.

    Raises
    ------
    GeardynInputError
        For an unknown name, a value outside the declared box or a share set leaving
        nothing to the last output gear.

    Examples
    --------
    >>> import geardyn
    >>> s = with_unknowns(geardyn.load("locomotive"), inertia=2.0, bearing_damping="xi")
    >>> round(s.train.gear("1").inertia / geardyn.load("locomotive").train.gear("1").inertia, 12)
    2.0
    """
    from geardyn.model.dimensionless import DimensionlessSystem

    box = unknowns_of(system)
    for name, value in values.items():
        if name not in box:
            raise GeardynInputError("unknown", name, f"no such unknown; valid: {', '.join(box)}")
        u = box[name]
        if u.choices:
            if value not in u.choices:
                raise GeardynInputError(name, value, f"must be one of {', '.join(u.choices)}")
        else:
            v = require_finite(name, value)
            if not u.low <= v <= u.high:
                raise GeardynInputError(name, value, f"must be within the declared box [{u.low:g}, {u.high:g}]")
    train = system.base_train          # the file's train: physical variants are applied again on top
    gears = []
    for g in train.gears:
        fm = float(values.get("mass", 1.0)) * float(values.get(f"mass_{g.name}", 1.0))
        fi = float(values.get("inertia", 1.0)) * float(values.get(f"inertia_{g.name}", 1.0))
        gears.append(dataclasses.replace(g, mass=g.mass * fm, inertia=g.inertia * fi))
    outputs = [g for g in gears if g.role == "output"]
    if any(k.startswith("share_") for k in values):
        inp = [g for g in gears if g.role == "input"]
        if len(inp) != 1:
            raise GeardynInputError("share", values, "needs exactly one input gear")
        line_force = inp[0].torque / inp[0].base_radius
        current = {g.name: g.torque / g.base_radius / line_force for g in outputs}
        shares = {g.name: float(values.get(f"share_{g.name}", current[g.name])) for g in outputs[:-1]}
        rest = 1.0 - sum(shares.values())
        if rest <= 0.0:
            raise GeardynInputError("share", shares, f"leaves {rest:.3g} of the input line force to gear "
                                    f"{outputs[-1].name} (must be > 0)")
        shares[outputs[-1].name] = rest
        gears = [dataclasses.replace(g, torque=shares[g.name] * line_force * g.base_radius) if g.name in shares else g
                 for g in gears]
    new = DimensionlessSystem(dataclasses.replace(train, gears=tuple(gears)), variant=system.variant)
    keep = {k: v for k, v in system.params.items()
            if k == "omega" or k.startswith(("b_", "e_m", "eps_n", "psi_n"))}
    reading = values.get("bearing_damping", "xi")
    xi = {}
    for g in new.train.gears:
        if g.bearing.rigid:
            continue
        for a in "xy":
            if reading == "xi":
                xi[f"xi_{g.name}{a}"] = 0.1
            elif reading == "zeta":
                xi[f"xi_{g.name}{a}"] = 0.1 * math.sqrt(new[f"k_{g.name}{a}"])
    return new.with_params(**keep, **xi)


# --------------------------------------------------------------------------- Eq. 11, transcribed
@dataclass(frozen=True)
class PrintedRow:
    """One row of Eq. 11 in the form ``z_r'' + sum acc + bearing + sum stiff f + sum damp x' = force + te``.

    acc: {coordinate: coefficient of its acceleration}; bearing: coefficient of the row's own
    bearing term ``2 xi x' + k f(x, b)`` (translation rows); stiff / damp: {mesh: coefficient of
    ``f(x_j, b)`` (with the stiffness variation ``1 + eps cos``) / of ``x_j'``}; force: constant
    right-hand side; te: {mesh: coefficient of ``omega^2 cos(omega tau + psi_j)``} on the right.
    """

    label: str
    acc: dict
    bearing: float
    stiff: dict
    damp: dict
    force: float
    te: dict


def _locomotive_parts(system):
    t = system.train
    names = [g.name for g in t.gears]
    meshes = [m.name for m in t.meshes]
    if names != ["1", "2", "3", "4"] or meshes != ["12", "13", "14"] or \
            any((m.gear_a, m.gear_b) != ("1", m.name[1]) for m in t.meshes) or \
            any(g.bearing.rigid for g in t.gears) or [m.key for m in t.meshes] != ["2", "3", "4"]:
        raise GeardynInputError("variant", "eq11", "Eq. 11 is written for the locomotive layout (gears 1-4 on "
                                "bearings, meshes 12, 13, 14 of gear 1)")
    return t


def eq11_rows(system, corrections=()) -> list[PrintedRow]:
    """The rows of Eq. 11 with the paper's coefficients computed from `system`.

    A transcription of the printed equation (Sec. 2.1), term by term, with the paper's
    definitions ``k_21 = kn2 M12/M1``, ``k_12 = kn2 M12/M2``, ``xi_21``, ``xi_12`` alike,
    ``a1 = sin(alpha)``, ``a2 = cos(alpha)``, ``e''_12 = -e_m2 w^2 cos``, ``e''_13 = +e_m3 w^2 cos``,
    ``e''_14 = -e_m4 w^2 cos``; ``M1j`` is the system's equivalent mass and ``M_i`` the
    translating masses.

    Parameters
    ----------
    system : DimensionlessSystem
        A locomotive-layout system (gears 1-4, meshes 12, 13, 14).
    corrections : sequence of str
        Names of :data:`CORRECTIONS` to apply; none gives the printed rows.

    Returns
    -------
    list of PrintedRow
        x1, y1, x2, y2, x3, y3, x4, y4, x12, x13, x14.

    Raises
    ------
    GeardynInputError
        For another layout or an unknown correction.

    Examples
    --------
    >>> import geardyn
    >>> rows = eq11_rows(geardyn.load("locomotive"))
    >>> [r.label for r in rows][-3:], rows[8].damp["12"] < 0 < rows[8].stiff["12"]
    (['x12', 'x13', 'x14'], True)
    """
    for c in corrections:
        if c not in CORRECTIONS:
            raise GeardynInputError("correction", c, f"unknown; valid: {', '.join(CORRECTIONS)}")
    fix = set(corrections)
    t = _locomotive_parts(system)
    v = system.params
    m12 = t.mesh("12")
    a1, a2 = abs(m12.projection[0]), abs(m12.projection[1])
    M = {g.name: g.mass for g in t.gears}
    M1 = {m.name[1]: t.equivalent_mass(m) for m in t.meshes}             # M12, M13, M14 by driven gear
    kn = {j: v[f"k_n{j}"] for j in "234"}
    xn = {j: v[f"xi_n{j}"] for j in "234"}
    mesh = {"2": "12", "3": "13", "4": "14"}

    def k_on(j, gear):      # k_12 = kn2 M12/M2 (on gear j), k_21 = kn2 M12/M1 (on gear 1)
        return kn[j] * M1[j] / M[gear]

    def xi_on(j, gear):
        return xn[j] * M1[j] / M[gear]

    rows = []
    # gear 1: x1 row  -a1 k21 f(x12) + a1 k31 f(x13) + a1 k41 f(x14) (and damping alike); y1 with a2, signs flipped
    for axis, a, sign in (("x", a1, 1.0), ("y", a2, -1.0)):
        s = {"2": -sign * a, "3": sign * a, "4": sign * a}
        rows.append(PrintedRow(f"{axis}1", {}, 1.0, {mesh[j]: s[j] * k_on(j, "1") for j in "234"},
                               {mesh[j]: 2 * s[j] * xi_on(j, "1") for j in "234"}, 0.0, {}))
    # gears 2, 3, 4: x2 +a1 k12, y2 -a2 k12; x3 -a1 k13, y3 +a2 k13; x4 -a1 k14, y4 +a2 k14
    for j, sx in (("2", 1.0), ("3", -1.0), ("4", -1.0)):
        for axis, a, sign in (("x", a1, sx), ("y", a2, -sx)):
            rows.append(PrintedRow(f"{axis}{j}", {}, 1.0, {mesh[j]: sign * a * k_on(j, j)},
                                   {mesh[j]: 2 * sign * a * xi_on(j, j)}, 0.0, {}))
    aa = a2 * a2

    def cross(k):    # the printed kn_k, or the derived k_k1 = kn_k M1k/M1
        return (kn[k] * M1[k] / M["1"], xn[k] * M1[k] / M["1"]) if "cross-couplings" in fix else (kn[k], xn[k])

    # x12: x12'' + a1(x1''-x2'') - a2(y1''-y2'') + a2^2 kn2 f(x12) - 2 a2^2 xi_n2 x12' - a2^2 kn3 f(x13)
    #      - 2 a2^2 xi_n3 x13' - a2^2 kn4 f(x14) - 2 a2^2 xi_n4 x14' = a2 (fm1 + fm2) + e''_12
    k2, x2 = cross("2")
    k3, x3 = cross("3")
    k4, x4 = cross("4")
    rows.append(PrintedRow("x12", {"x1": a1, "x2": -a1, "y1": -a2, "y2": a2}, 0.0,
                           {"12": aa * kn["2"], "13": -aa * k3, "14": -aa * k4},
                           {"12": (2 if "x12-damping-sign" in fix else -2) * aa * xn["2"], "13": -2 * aa * x3,
                            "14": -2 * aa * x4},
                           a2 * (v["f_m1"] + v["f_m2"]),
                           {"12": (1.0 if "te-signs" in fix else -1.0) * v["e_m2"]}))
    # x13: x13'' - a1(x1''-x3'') + a2(y1''-y3'') - a2^2 kn2 f(x12) - 2 a2^2 xi_n2 x12' + a2^2 kn3 f(x13)
    #      + 2 a2^2 xi_n3 x13' + a2^2 kn4 f(x14) + 2 a2^2 xi_n4 x14' = -a2 (fm1 + fm3) + e''_13
    rows.append(PrintedRow("x13", {"x1": -a1, "x3": a1, "y1": a2, "y3": -a2}, 0.0,
                           {"12": -aa * k2, "13": aa * kn["3"], "14": aa * k4},
                           {"12": -2 * aa * x2, "13": 2 * aa * xn["3"], "14": 2 * aa * x4},
                           -a2 * (v["f_m1"] + v["f_m3"]), {"13": v["e_m3"]}))
    # x14: x14'' + a2(x1''-x4'') + a2(y1''-y4'') - a2^2 kn2 f(x12) - 2 a2^2 xi_n2 x12' - a2^2 kn3 f(x13)
    #      - 2 a2^2 xi_n3 x13' + a2^2 kn4 f(x14) + 2 a2^2 xi_n4 x14' = -a2 (fm1 + fm4) + e''_14
    ax = a1 if "x14-row-a1" in fix else a2
    ax = -ax if "x14-row-projection" in fix else ax
    s13 = 1.0 if "x14-row-13-sign" in fix else -1.0
    rows.append(PrintedRow("x14", {"x1": ax, "x4": -ax, "y1": a2, "y4": -a2}, 0.0,
                           {"12": -aa * k2, "13": s13 * aa * k3, "14": aa * kn["4"]},
                           {"12": -2 * aa * x2, "13": s13 * 2 * aa * x3, "14": 2 * aa * xn["4"]},
                           -a2 * (v["f_m1"] + v["f_m4"]),
                           {"14": (1.0 if "te-signs" in fix else -1.0) * v["e_m4"]}))
    return rows


def eq11_compiled(system, corrections=(), reduced: CompiledSystem | None = None) -> CompiledSystem:
    """The reduced-form arrays of the (possibly corrected) printed Eq. 11.

    The printed mesh rows hold the accelerations of the gear centres (``a1 (x1'' - x2'')``
    ...). Each is replaced by its own row's right-hand side, ``z'' = (I - L) rhs`` (no row
    that L reads has accelerations of its own), which leaves every row a linear
    combination of bearing forces, mesh forces, constants and transmission-error terms:
    what the kernels' tables hold. Mesh stiffness and damping share one weight per row in
    those tables; where the printed rows give them different weights (the x12 damping sign)
    the difference goes to a force-free damping row (bearing stiffness 0, gap 0, unit damping)
    on that mesh's coordinate.

    Parameters
    ----------
    system : DimensionlessSystem
        The system whose coefficients fill the rows (its own variant is ignored here).
    corrections : sequence of str
        Names of :data:`CORRECTIONS`.
    reduced : CompiledSystem, optional
        The derived reduced form of `system` (labels, static-load signs, parameter values).

    Returns
    -------
    CompiledSystem
        ``form = "reduced"``, the derived form's coordinates, meshes and mesh signs.

    Raises
    ------
    GeardynInputError
        For a system that is not of the locomotive layout.

    Examples
    --------
    >>> import geardyn
    >>> cs = eq11_compiled(geardyn.load("locomotive"))
    >>> cs.coordinate_labels[-3:], len(cs.bearing_coord)
    (('x12', 'x13', 'x14'), 9)
    """
    from geardyn.model.reduced import reduce

    red = reduced if reduced is not None else reduce(system._compile_full(), system)
    if tuple(red.harmonics) != (1, 1):
        raise GeardynInputError("variant", "eq11", "Eq. 11 is printed for one harmonic of stiffness and "
                                f"transmission error; this system has {red.harmonics}")
    labels = list(red.coordinate_labels)
    n, nm = len(labels), red.n_mesh
    rows = eq11_rows(system, corrections)
    if [r.label for r in rows] != labels:
        raise GeardynInputError("variant", "eq11", f"coordinates {labels} are not those of Eq. 11")
    index = {lab: k for k, lab in enumerate(labels)}
    mesh_index = {m: j for j, m in enumerate(red.mesh_labels)}
    L = np.zeros((n, n))
    S, D, T = np.zeros((n, nm)), np.zeros((n, nm)), np.zeros((n, nm))
    F = np.zeros(n)
    nb = len(red.bearing_coord)
    Bc = np.zeros((n, nb))
    bearing_of = {int(c): i for i, c in enumerate(red.bearing_coord)}
    for r, row in enumerate(rows):
        for lab, c in row.acc.items():
            L[r, index[lab]] = c
        if row.bearing:
            Bc[r, bearing_of[r]] = row.bearing
        for m, c in row.stiff.items():
            S[r, mesh_index[m]] = c
        for m, c in row.damp.items():
            D[r, mesh_index[m]] = c
        for m, c in row.te.items():
            T[r, mesh_index[m]] = c
        F[r] = row.force
    if np.any(L[np.flatnonzero(L.any(axis=0))]):
        raise GeardynInputError("variant", "eq11", "an acceleration read by another row has its own couplings")
    E = np.eye(n) - L                     # z'' = E rhs, exact since L @ L = 0
    Seff, Deff, Teff, Feff, Beff = E @ S, E @ D, E @ T, E @ F, E @ Bc
    khat, chat = red.get("mesh_stiffness"), red.get("mesh_damping")
    B = (Seff / khat[None, :]).T                                        # (nm, n)
    delta = Deff - Seff / khat[None, :] * chat[None, :]                 # damping the mesh tables do not carry
    scale = max(float(np.abs(Deff).max()), 1e-300)
    extra = [j for j in range(nm) if np.abs(delta[:, j]).max() > 1e-13 * scale]
    te_rows = red.te_accel_coord
    for j in range(nm):
        off = np.delete(Teff[:, j], te_rows[j])
        if np.any(off != 0):
            raise GeardynInputError("variant", "eq11", "a transmission-error term outside its mesh row")
    mesh_coord = [int(red.G_idx[j, 0]) for j in range(nm)]
    bearing_coord = list(int(c) for c in red.bearing_coord) + [mesh_coord[j] for j in extra]
    Bb = np.concatenate([Beff.T, delta[:, extra].T], axis=0) if extra else Beff.T
    layout_old = red.layout
    layout = Layout(len(bearing_coord), nm, n)
    column = np.zeros(layout.n_rows)
    column[layout.omega] = red.column[layout_old.omega]
    for name in Layout.NAMES:
        old = red.column[layout_old.block(name)]
        if name == "bearing_stiffness":
            new = np.concatenate([old, np.zeros(len(extra))])
        elif name == "bearing_damping":
            new = np.concatenate([old, np.ones(len(extra))])
        elif name == "bearing_gap":
            new = np.concatenate([old, np.zeros(len(extra))])
        elif name == "te_amplitude":
            new = np.array([Teff[te_rows[j], j] for j in range(nm)])
        elif name == "force":
            new = Feff
        else:
            new = old
        column[layout.block(name)] = new
    bearing_idx, bearing_val = sparse_rows(Bb)
    B_idx, B_val = sparse_rows(B)
    return dataclasses.replace(red, bearing_coord=np.array(bearing_coord, dtype=np.int64), bearing_idx=bearing_idx,
                               bearing_val=bearing_val, B_idx=B_idx, B_val=B_val, column=column)


# --------------------------------------------------------------------------- evaluating the arrays
def compiled_rhs(cs: CompiledSystem, z: np.ndarray, tau: float = 0.0) -> np.ndarray:
    """The right-hand side of a compiled system in NumPy (the equations of compiled.py).

    An evaluation of the tables independent of the generated kernels, for checks and
    linearisations.

    Parameters
    ----------
    cs : CompiledSystem
    z : numpy.ndarray
        State (positions then velocities), length ``2 cs.n_coord``.
    tau : float
        Dimensionless time.

    Returns
    -------
    numpy.ndarray
        ``dz/dtau``.

    Examples
    --------
    >>> import geardyn
    >>> s = geardyn.load("single-pair")
    >>> cs = s.compile("reduced")
    >>> compiled_rhs(cs, np.zeros(2)).shape
    (2,)
    """
    if tuple(cs.harmonics) != (1, 1):
        raise GeardynInputError("harmonics", cs.harmonics, "compiled_rhs evaluates the one-harmonic tables only")
    n = cs.n_coord
    p, v = z[:n], z[n:]
    omega = cs.column[cs.layout.omega]
    pc, ps = cs.get("phase_cos"), cs.get("phase_sin")
    c = math.cos(omega * tau) * pc - math.sin(omega * tau) * ps
    s = math.sin(omega * tau) * pc + math.cos(omega * tau) * ps
    te = cs.get("te_amplitude")
    x = np.array([np.dot(cs.G_val[j], p[cs.G_idx[j]]) for j in range(cs.n_mesh)]) - cs.te_in_deformation * te * c
    xv = np.array([np.dot(cs.G_val[j], v[cs.G_idx[j]]) for j in range(cs.n_mesh)]) \
        + cs.te_in_deformation * te * omega * s
    gm = cs.get("mesh_gap")
    P = cs.get("mesh_stiffness") * (1 + cs.get("mesh_variation") * c) * (x - np.clip(x, -gm, gm)) \
        + cs.get("mesh_damping") * xv
    bc = cs.bearing_coord
    gb = cs.get("bearing_gap")
    R = cs.get("bearing_stiffness") * (p[bc] - np.clip(p[bc], -gb, gb)) + cs.get("bearing_damping") * v[bc]
    acc = cs.get("force").copy()
    for i in range(len(bc)):
        np.subtract.at(acc, cs.bearing_idx[i], R[i] * cs.bearing_val[i])
    for j in range(cs.n_mesh):
        np.subtract.at(acc, cs.B_idx[j], P[j] * cs.B_val[j])
        if cs.te_accel_coord[j] >= 0:
            acc[cs.te_accel_coord[j]] += te[j] * omega * omega * c[j]
    return np.concatenate([v, acc])


def static_point(cs: CompiledSystem, start: np.ndarray) -> np.ndarray:
    """The equilibrium of the unforced system (no stiffness variation, no transmission error).

    Newton on the piecewise-linear field from `start`: exact in one step inside a region
    of fixed contacts, repeated until the contacts stop changing.

    Parameters
    ----------
    cs : CompiledSystem
    start : numpy.ndarray
        A state in `cs`'s coordinates (positions then velocities).

    Returns
    -------
    numpy.ndarray
        The equilibrium state (velocities zero).
    """
    quiet = unforced(cs)
    z = np.array(start, dtype=float)
    z[cs.n_coord:] = 0.0
    for _ in range(20):
        J = jacobian(quiet, z)
        step = np.linalg.solve(J, compiled_rhs(quiet, z))
        z = z - step
        if np.max(np.abs(step)) <= 1e-12 * (1 + np.max(np.abs(z))):
            break
    return z


def unforced(cs: CompiledSystem) -> CompiledSystem:
    """The same arrays with no stiffness variation and no transmission error (the meshing state)."""
    col = cs.column.copy()
    lay = cs.layout
    col[lay.block("mesh_variation")] = 0.0
    col[lay.block("te_amplitude")] = 0.0
    return cs.with_column(col)


#: relative step of `jacobian`'s central differences
JACOBIAN_STEP = 1e-7
#: ... in `linear_stability`: the field is linear in the contact region, so a larger step
#: only lowers the round-off (about eps / h of each entry), as long as every perturbed
#: state stays in the region (checked, else the step is cut by tens, four times at most)
STABILITY_STEP = 1e-3


def jacobian(cs: CompiledSystem, z: np.ndarray, h: float = JACOBIAN_STEP) -> np.ndarray:
    """d(rhs)/dz by central differences (exact for the piecewise-linear field inside a region)."""
    n = len(z)
    J = np.zeros((n, n))
    for k in range(n):
        dz = np.zeros(n)
        dz[k] = h * max(1.0, abs(z[k]))
        J[:, k] = (compiled_rhs(cs, z + dz) - compiled_rhs(cs, z - dz)) / (2 * dz[k])
    return J


def linear_stability(system, compiled: CompiledSystem | None = None) -> dict:
    """Eigenvalues of the linearisation about the meshing state (every mesh and bearing in contact).

    The field is piecewise linear: inside the region where every mesh and every bearing is
    outside its clearance (the region of the static operating point), with the stiffness
    variation and the transmission error removed, it is ``z' = J z + c`` with a constant
    Jacobian ``J``. Its eigenvalues decide the linear stability of the meshing state.
    ``J`` is evaluated (central differences of :func:`compiled_rhs`, exact for a linear
    field up to round-off) at the derived model's mean static state, which lies in that
    region.

    Parameters
    ----------
    system : DimensionlessSystem
        Any variant; its reduced form is linearised unless `compiled` is given.
    compiled : CompiledSystem, optional
        Reduced-form arrays to linearise instead (e.g. :func:`eq11_compiled` with some
        corrections), in `system`'s coordinates.

    Returns
    -------
    dict
        ``max_real`` (largest real part), ``stable`` (all real parts < -tolerance),
        ``unstable`` (the eigenvalues with real part > tolerance), ``neutral`` (|real
        part| <= tolerance), ``tolerance``, ``eigenvalues`` (largest real part first),
        ``state``, ``in_region`` (every mesh and bearing of the state is in contact).
        The tolerance is the square root of the differences' round-off (eps / h of each
        entry) times the norm of ``J``: a double zero eigenvalue, such as the neutral mode
        of the Eq. 11 rows with the damping sign corrected, moves by up to that much, to a
        real pair +-d or a complex one +-i d as the machine's arithmetic falls. Within it a
        real part counts as zero. ``J`` is taken with a relative step of
        `STABILITY_STEP` (cut while a perturbed state leaves the region), which keeps d
        near 1e-14 and the tolerance near 3e-6 for the locomotive; with the step of 1e-7
        of `jacobian`, d was 7e-6 and the verdict depended on the machine.

    Examples
    --------
    >>> import geardyn
    >>> linear_stability(geardyn.load("locomotive"))["stable"]
    True
    """
    from geardyn.model.reduced import transformation

    cs = compiled if compiled is not None else system.compile("reduced")
    A, _, _ = transformation(system)
    full = system.static_state()
    n_full = A.shape[0]
    z = np.concatenate([(A @ full[:n_full])[:-1], np.zeros(n_full - 1)])   # mean state: no TE shift
    for step in STABILITY_STEP * 10.0 ** -np.arange(5):     # the largest that keeps the states in the region
        if all(_in_contact_region(cs, z + sign * dz) for sign in (-1, 1)
               for dz in np.diag(step * np.maximum(1.0, np.abs(z)))):
            break
    J = jacobian(unforced(cs), z, step)
    eig = np.linalg.eigvals(J)
    eig = eig[np.argsort(-eig.real)]
    tol = math.sqrt(np.finfo(float).eps / step) * max(1.0, float(np.linalg.norm(J, 2)))
    return {"max_real": float(eig.real.max()), "stable": bool(eig.real.max() < -tol),
            "unstable": [complex(e) for e in eig if e.real > tol],
            "neutral": [complex(e) for e in eig if abs(e.real) <= tol], "tolerance": tol, "eigenvalues": eig,
            "state": z, "in_region": _in_contact_region(cs, z)}


def _in_contact_region(cs: CompiledSystem, z: np.ndarray) -> bool:
    """Every mesh and every (real) bearing of state z is outside its clearance."""
    n = cs.n_coord
    x = np.array([np.dot(cs.G_val[j], z[:n][cs.G_idx[j]]) for j in range(cs.n_mesh)])
    real_bearings = cs.get("bearing_stiffness") > 0
    return bool(np.all(np.abs(x) > cs.get("mesh_gap"))
                and np.all(np.abs(z[cs.bearing_coord][real_bearings]) > cs.get("bearing_gap")[real_bearings]))
