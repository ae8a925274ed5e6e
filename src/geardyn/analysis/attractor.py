"""Settle parameter points onto their attractors and classify them.

For an ensemble of points (each with its own parameter column and initial state):
run the transient in chunks of forcing periods until the sigma_n points repeat with
some period n (early termination) or the transient limit is reached; then record a
window (a few response periods if periodic, 2 x max_period periods otherwise) with
the tangent vector for the Lyapunov exponent, and classify every mesh.
Members never interact, so a point's result does not depend on its ensemble.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, asdict

import numpy as np

from geardyn.analysis.classify import (DEFAULT_LYAPUNOV_TOLERANCE, DEFAULT_MAX_PERIOD,
                                       DEFAULT_PERIOD_TOLERANCE, classify_mesh, settled_period)
from geardyn.analysis.lyapunov import from_log_growth
from geardyn.errors import GeardynInputError
from geardyn.integrate import DEFAULT_RESOLUTION, MIN_STEPS_PER_PERIOD, run_fixed, steps_per_period
from geardyn.model.compiled import CompiledSystem


@dataclass(frozen=True)
class SolverConfig:
    """How each parameter point is integrated and classified (all in forcing periods)."""

    method: str = "rk4"
    resolution: float = DEFAULT_RESOLUTION       # h * omega_max
    min_steps: int = MIN_STEPS_PER_PERIOD        # steps per forcing period, at least
    transient_min: int = 16
    transient_max: int = 256
    chunk: int = 16
    record_min: int = 16                         # recorded periods of a periodic motion, at least
    max_period: int = DEFAULT_MAX_PERIOD
    period_tolerance: float = DEFAULT_PERIOD_TOLERANCE
    settle_tolerance: float = DEFAULT_PERIOD_TOLERANCE / 10
    lyapunov: bool = True
    lyapunov_tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE
    early_stop: bool = True
    samples: int = 256                           # sigma_n points kept per point

    def __post_init__(self):
        from geardyn.integrate import FIXED_METHODS

        if self.method not in FIXED_METHODS:
            raise GeardynInputError("method", self.method, f"sweeps use a fixed-step method ({', '.join(FIXED_METHODS)}); "
                                    "the adaptive dopri5 is available in simulate")
        for name in ("transient_min", "transient_max", "chunk", "record_min", "max_period", "samples", "min_steps"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise GeardynInputError(name, value, "must be a positive integer")
        if self.transient_min > self.transient_max:
            raise GeardynInputError("transient_min", self.transient_min, f"must be <= transient_max ({self.transient_max})")
        for name in ("resolution", "period_tolerance", "settle_tolerance", "lyapunov_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise GeardynInputError(name, value, "must be a positive number")

    @property
    def record_max(self) -> int:
        return 2 * self.max_period

    def as_attrs(self) -> dict:
        return {f"solver_{k}": (int(v) if isinstance(v, bool) else v) for k, v in asdict(self).items()}


@dataclass
class PointResult:
    """Classification of one parameter point (arrays over meshes)."""

    status: str                      # "ok", "diverged"
    period: np.ndarray
    impacts_drive: np.ndarray
    impacts_back: np.ndarray
    impact_state: np.ndarray
    motion: list
    motion_nti: list
    lyapunov: float
    kv_max: np.ndarray
    kv_min: np.ndarray
    poincare_x: np.ndarray           # (nm, samples), NaN-padded
    poincare_v: np.ndarray
    transient_periods: int
    record_periods: int
    steps_per_period: int
    final_state: np.ndarray = field(repr=False)

    @classmethod
    def failed(cls, status: str, n_mesh: int, samples: int, state: np.ndarray, n_steps: int,
               transient: int) -> "PointResult":
        nan = np.full(n_mesh, np.nan)
        return cls(status, np.zeros(n_mesh, int), np.zeros(n_mesh, int), np.zeros(n_mesh, int),
                   np.full(n_mesh, -1), [status] * n_mesh, [status] * n_mesh, float("nan"), nan.copy(),
                   nan.copy(), np.full((n_mesh, samples), np.nan), np.full((n_mesh, samples), np.nan),
                   transient, 0, n_steps, state)


def drive_flank_extremes(kv_max: np.ndarray, kv_min: np.ndarray, mesh_sign: np.ndarray):
    """Extremes of sign * K_v: the load on each mesh's drive flank counts positive.

    Meshes 13 and 14 of the locomotive carry their static load on x = -b, so their
    raw K_v = F/(Km b_c) is negative when loaded; K_vmax is the largest drive-flank load.
    """
    sign = np.asarray(mesh_sign, dtype=float)
    high = np.where(sign > 0, kv_max, -kv_min)
    low = np.where(sign > 0, kv_min, -kv_max)
    return high, low


def omega_max(system) -> float:
    """Fastest linear mode (dimensionless) of a DimensionlessSystem, for the step size."""
    return float(system.natural_frequencies().max())


def settle_points(compiled: CompiledSystem, columns: np.ndarray, states: np.ndarray, fastest_mode: float,
                  config: SolverConfig = SolverConfig()) -> list[PointResult]:
    """Settle and classify every member (columns (n_rows, M), states (2 n_coord, M)).

    fastest_mode: the fastest linear mode of each member's system (scalar or (M,)); it
    sets that member's steps per period, so a member's numbers never depend on the others.
    """
    columns = np.asarray(columns, dtype=float)
    states = np.asarray(states, dtype=float)
    M = columns.shape[1]
    omegas = columns[0]
    fastest = np.broadcast_to(np.asarray(fastest_mode, dtype=float), omegas.shape)
    n_steps = np.array([steps_per_period(w, f, config.resolution, config.min_steps) for w, f in zip(omegas, fastest)])
    results: list[PointResult | None] = [None] * M
    for N in np.unique(n_steps):
        members = np.flatnonzero(n_steps == N)
        for m, res in zip(members, _settle_group(compiled, columns[:, members], states[:, members], int(N), config)):
            results[m] = res
    return results  # type: ignore[return-value]


def _settle_group(cs: CompiledSystem, columns, states, n_steps, config: SolverConfig) -> list[PointResult]:
    M = columns.shape[1]
    nm = cs.n_mesh
    state = states.copy()
    history = [[] for _ in range(M)]          # sigma_n points (x and v of all meshes) per member
    done_transient = np.zeros(M, dtype=int)
    detected = np.zeros(M, dtype=int)
    diverged = np.zeros(M, dtype=bool)
    active = np.arange(M)
    keep = 2 * config.max_period + 2
    for m in range(M):
        history[m].append(_features(cs, columns[:, m], state[:, m]))
    while active.size:
        run = run_fixed(cs, columns[:, active], state[:, active], config.chunk, n_steps, method=config.method)
        state[:, active] = run.state
        still = []
        for i, m in enumerate(active):
            done_transient[m] += config.chunk
            if run.diverged[i]:
                diverged[m] = True
                continue
            pts = np.concatenate([run.section_x[1:, :, i], run.section_v[1:, :, i]], axis=1)
            history[m].extend(pts)
            del history[m][:-keep]
            if config.early_stop and done_transient[m] >= config.transient_min:
                n = settled_period(np.array(history[m]), config.max_period, config.settle_tolerance)
                if n:
                    detected[m] = n
                    continue
            if done_transient[m] < config.transient_max:
                still.append(m)
        active = np.array(still, dtype=int)
    results: list[PointResult | None] = [None] * M
    record = np.where(detected > 0, np.maximum(config.record_min, 2 * detected), config.record_max)
    for m in np.flatnonzero(diverged):
        results[m] = PointResult.failed("diverged", nm, config.samples, state[:, m], n_steps, int(done_transient[m]))
    for R in np.unique(record[~diverged]):
        members = np.flatnonzero((record == R) & ~diverged)
        run = run_fixed(cs, columns[:, members], state[:, members], int(R), n_steps, method=config.method,
                        with_tangent=config.lyapunov)
        for i, m in enumerate(members):
            if run.diverged[i]:
                results[m] = PointResult.failed("diverged", nm, config.samples, run.state[:, i], n_steps,
                                                int(done_transient[m]))
                continue
            results[m] = _classify(run, i, columns[0, m], n_steps, config, int(done_transient[m]), int(R),
                                   cs.mesh_sign)
    return results  # type: ignore[return-value]


def _features(cs: CompiledSystem, column: np.ndarray, state: np.ndarray) -> np.ndarray:
    """sigma_n features (x_j, v_j) of a state at a period start (phase 0)."""
    n = cs.n_coord
    G = np.zeros((cs.n_mesh, n))
    for j in range(cs.n_mesh):
        np.add.at(G[j], cs.G_idx[j], cs.G_val[j])
    e = cs.te_in_deformation * column[cs.layout.block("te_amplitude")]
    pc, ps = column[cs.layout.block("phase_cos")], column[cs.layout.block("phase_sin")]
    x = G @ state[:n] - e * pc
    v = G @ state[n:] + e * column[0] * ps
    return np.concatenate([x, v])


def _classify(run, i, omega, n_steps, config: SolverConfig, transient, R, mesh_sign) -> PointResult:
    nm = run.section_x.shape[1]
    period_len = 2 * math.pi / omega
    lyap = from_log_growth(run.log_growth[:, i], period_len) if config.lyapunov else float("nan")
    motions = []
    for j in range(nm):
        section = np.stack([run.section_x[:, j, i], run.section_v[:, j, i]], axis=1)
        motions.append(classify_mesh(section, run.impacts_drive[:, j, i], run.impacts_back[:, j, i], lyap,
                                     max_period=config.max_period, tolerance=config.period_tolerance,
                                     lyapunov_tolerance=config.lyapunov_tolerance))
    kv_high, kv_low = drive_flank_extremes(run.kv_max[:, :, i].max(axis=0), run.kv_min[:, :, i].min(axis=0),
                                           mesh_sign)
    S = config.samples
    px = np.full((nm, S), np.nan)
    pv = np.full((nm, S), np.nan)
    pts_x = run.section_x[1:, :, i].T
    pts_v = run.section_v[1:, :, i].T
    k = min(S, pts_x.shape[1])
    px[:, :k] = pts_x[:, -k:]
    pv[:, :k] = pts_v[:, -k:]
    return PointResult(
        status="ok",
        period=np.array([mm.period for mm in motions]),
        impacts_drive=np.array([mm.impacts_drive for mm in motions]),
        impacts_back=np.array([mm.impacts_back for mm in motions]),
        impact_state=np.array([mm.impact_state for mm in motions]),
        motion=[mm.motion for mm in motions], motion_nti=[mm.motion_nti for mm in motions],
        lyapunov=lyap, kv_max=kv_high, kv_min=kv_low,
        poincare_x=px, poincare_v=pv, transient_periods=transient, record_periods=R,
        steps_per_period=n_steps, final_state=run.state[:, i].copy())
