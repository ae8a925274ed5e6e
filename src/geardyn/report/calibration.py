"""First grazing of a mesh, its sensitivity to the undeclared parameters, calibration.

The paper does not give masses, inertias, the output-torque split or the phase
(MODEL_NOTES.md section 3). Its first grazing point (omega = 0.7164 for mesh 12) is
set by how close the transmission-error forcing is to the mode dominated by mesh 12,
and that mode's frequency, relative to omega_n, depends on the ratio of translating
mass to rotating inertia. The rotating inertia is the least known of them: each shaft
carries more than its gear (motor rotor, couplings, wheelset), so --calibrate scales
all rotating inertias by one factor kappa until the first grazing lands on the paper's
value. Bearing damping keeps the Table 1 reading xi_ix = 0.1 throughout.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from geardyn.analysis.attractor import omega_max, settle_points
from geardyn.model.states import initial_state
from geardyn.options import SolverOptions
from geardyn.errors import GeardynInputError
from geardyn.model.dimensionless import DimensionlessSystem

GRAZING_CONFIG = SolverOptions(transient_max=128, max_period=8, record_min=8, lyapunov=False, samples=16)
from geardyn.report.paper import GRAZING_OMEGA as PAPER_GRAZING  # noqa: E402  (the --calibrate target)


class _Settler:
    """Settles one point of `system` at any omega: the reduced form is compiled, and its fastest
    linear mode found, once. Omega is row 0 of the parameter column and enters nothing else of
    the compiled tables (``analysis.orbits.parameter_column``) nor the linear modes, so each
    point is what ``system.with_params(omega=w)`` compiled would give, bit for bit (checked in
    tests/test_identify.py) at a fraction of the cost (1.4 ms + 2 ms a point saved)."""

    def __init__(self, system: DimensionlessSystem):
        self.compiled = system.compile("reduced")
        self.fastest = omega_max(system)

    def __call__(self, omega: float, state: np.ndarray, config: SolverOptions):
        column = self.compiled.column.copy()
        column[0] = float(omega)
        return settle_points(self.compiled, column[:, None], state[:, None], self.fastest, config)[0]


def _point(settle: _Settler, omega: float, state: np.ndarray, pair_index: int, config: SolverOptions):
    res = settle(omega, state, config)
    return not res.failed and res.impact_state[pair_index] > 0, res


def first_grazing(system: DimensionlessSystem, pair: str | None = None, lo: float = 0.1, hi: float = 2.0,
                  step: float = 0.02, tolerance: float = 2e-4, config: SolverOptions = GRAZING_CONFIG) -> float:
    """Lowest omega at which `pair` starts to impact, following the non-impacting branch up.

    A continuation sweep from `lo` in `step` brackets the first impacting point; then
    bisection, always continuing from the last non-impacting state, narrows it to
    `tolerance`. NaN if no impact occurs below `hi`.
    """
    labels = list(system.mesh_labels)
    pair = pair or labels[0]
    if pair not in labels:
        raise GeardynInputError("pair", pair, f"no such mesh (meshes are {', '.join(labels)})")
    j = labels.index(pair)
    state = initial_state(system.with_params(omega=lo), "reduced")
    settle = _Settler(system)
    hit, res = _point(settle, lo, state, j, config)
    if hit:
        return float(lo)
    state = res.final_state
    below = lo
    while below < hi:
        above = min(below + step, hi)
        hit, res = _point(settle, above, state, j, config)
        if hit:
            break
        state, below = res.final_state, above
    else:
        return float("nan")
    if not hit:
        return float("nan")
    while above - below > tolerance:
        mid = 0.5 * (below + above)
        hit, res = _point(settle, mid, state, j, config)
        if hit:
            above = mid
        else:
            below, state = mid, res.final_state
    return 0.5 * (below + above)


def with_inertia_factor(system: DimensionlessSystem, kappa: float, bearing_xi: float | None = 0.1) -> DimensionlessSystem:
    """All rotating inertias times kappa; bearing damping re-read as xi_ix = bearing_xi."""
    if not (kappa > 0 and math.isfinite(kappa)):
        raise GeardynInputError("kappa", kappa, "must be a positive number")
    train = system.base_train          # the file's train; the system's variant is applied again on top
    gears = tuple(dataclasses.replace(g, inertia=g.inertia * kappa) for g in train.gears)
    new = DimensionlessSystem(dataclasses.replace(train, gears=gears), variant=system.variant)
    # carry over the parameters that do not depend on the masses (clearances, TE, phase)
    new = new.with_params(**{k: v for k, v in system.params.items()
                             if k == "omega" or k.startswith(("b_", "e_m", "eps_n", "psi_n"))})
    if bearing_xi is not None:
        new = new.with_params(**{f"xi_{g.name}{a}": bearing_xi for g in train.gears if not g.bearing.rigid for a in "xy"})
    return new


@dataclass(frozen=True)
class Variant:
    name: str
    assumption: str
    system: DimensionlessSystem


def assumption_variants(system: DimensionlessSystem) -> list[Variant]:
    """One change at a time of each declared assumption of the locomotive preset."""
    train = system.train
    out = [Variant("preset", "as declared in the preset", system)]
    out.append(Variant("inertia: ring", "I = M Rb^2 (the paper's identity M1j = M1 Mj/(M1+Mj))",
                       with_inertia_factor(system, 1 / (0.5 / math.cos(math.radians(20)) ** 2))))
    out.append(Variant("inertia x2", "rotating inertias doubled (attached shaft masses)", with_inertia_factor(system, 2.0)))
    out.append(Variant("translating mass x2", "gear-centre masses doubled (shafts, bearings)",
                       _scaled_masses(system, 2.0)))
    outputs = [g for g in train.gears if g.role == "output"]
    if len(outputs) == 3:
        for share in (0.40, 0.49):
            out.append(Variant(f"torque split {share:.2f}/{share:.2f}/{1 - 2 * share:.2f}",
                               "load share of gears 2 and 3 (fan gear takes the rest)",
                               _with_split(system, share)))
    bearing = {f"xi_{g.name}{a}": 0.1 * math.sqrt(system[f"k_{g.name}{a}"])
               for g in train.gears if not g.bearing.rigid for a in "xy"}
    if bearing:
        out.append(Variant("bearing damping as zeta", "Table 1's 0.1 read as zeta = C/(2 sqrt(K M))",
                           system.with_params(**bearing)))
    out.append(Variant("phase psi_0 = pi/2", "stiffness and TE phase (not given)", system.with_params(psi_0=math.pi / 2)))
    return out


def _scaled_masses(system, factor):
    train = system.base_train
    gears = tuple(dataclasses.replace(g, mass=g.mass * factor) for g in train.gears)
    new = DimensionlessSystem(dataclasses.replace(train, gears=gears), variant=system.variant)
    return new.with_params(**{f"xi_{g.name}{a}": 0.1 for g in train.gears if not g.bearing.rigid for a in "xy"})


def _with_split(system, share):
    """Output loads 2 and 3 take `share` of the input line force each, gear 4 the rest."""
    train = system.base_train
    line_force = next(g.torque / g.base_radius for g in train.gears if g.role == "input")
    shares = {"2": share, "3": share, "4": 1 - 2 * share}
    gears = tuple(dataclasses.replace(g, torque=shares[g.name] * line_force * g.base_radius) if g.name in shares else g
                  for g in train.gears)
    new = DimensionlessSystem(dataclasses.replace(train, gears=gears), variant=system.variant)
    return new.with_params(**{k: v for k, v in system.params.items() if not k.startswith("f_m")})


def sensitivity(system: DimensionlessSystem, pair: str = "12", known: float | None = None) -> list[dict]:
    """First grazing omega of `pair` under each assumption variant.

    Parameters
    ----------
    system : DimensionlessSystem
    pair : str
        The mesh.
    known : float, optional
        ``first_grazing(system, pair)`` when already computed (the preset row): not
        computed again.

    Returns
    -------
    list of dict
        ``variant``, ``assumption``, ``first_grazing``, ``shift`` (from the preset row).
    """
    rows = []
    base = None
    for k, v in enumerate(assumption_variants(system)):
        w = float(known) if (k == 0 and known is not None) else first_grazing(v.system, pair)
        base = w if base is None else base
        rows.append({"variant": v.name, "assumption": v.assumption, "first_grazing": w, "shift": w - base})
    return rows


def calibrate_inertia(system: DimensionlessSystem, target: float = PAPER_GRAZING, pair: str = "12",
                      bracket=(1.0, 8.0), tolerance: float = 1e-3) -> tuple[float, DimensionlessSystem, float]:
    """kappa such that the first grazing of `pair` is at `target` (bisection in log kappa).

    Returns (kappa, calibrated system, its first grazing). The grazing omega rises with
    kappa (measured: 0.43 at 1, 0.65 at 3, 0.81 at 5 for the locomotive preset).
    """
    lo, hi = bracket
    g_lo = first_grazing(with_inertia_factor(system, lo), pair)
    g_hi = first_grazing(with_inertia_factor(system, hi), pair)
    if not (g_lo <= target <= g_hi):
        raise GeardynInputError("calibration", f"grazing {g_lo:.4g}..{g_hi:.4g} for kappa {lo}..{hi}",
                                f"does not bracket the target {target}")
    for _ in range(30):
        mid = math.sqrt(lo * hi)
        g = first_grazing(with_inertia_factor(system, mid), pair)
        if abs(g - target) <= tolerance:
            return mid, with_inertia_factor(system, mid), g
        if g < target:
            lo = mid
        else:
            hi = mid
    mid = math.sqrt(lo * hi)
    calibrated = with_inertia_factor(system, mid)
    return mid, calibrated, first_grazing(calibrated, pair)
