"""geardyn against its peers on the single pair: the same work, side by side, one run.

    python benchmarks/bench_peers.py [--repeats N]
    pip install ".[peers]"      # jax, diffrax, pynamicalsys (each is skipped if missing)

Single pair preset, reduced form, classic RK4, 64 steps per forcing period, float64,
from the static state. Every peer integrates the same equations (written here by hand
from the generated source, `geardyn.integrate.equations(cs).source`); before any number
is reported its final states are compared with geardyn's on the members that never
leave contact (no clearance crossing, so the comparison is not spoiled by chaos).

Measures (ns per trajectory-step = wall time / (members * periods * 64)):
1. ensemble, 256 omegas x 200 periods: geardyn run_fixed, diffrax (jit + vmap),
   pynamicalsys (evolve_system per member: it has no per-member-parameter ensemble),
   a hand-written numba loop over all members, SciPy solve_ivp RK45 (a few members).
2. one trajectory: geardyn run_fixed (M = 1) against a plain numba loop.
3. 301-point omega sweep, 200 + 64 periods per point, as one plain ensemble.
4. the second thread: geardyn's 301-member ensemble, parallel=True over serial: the ratio
   of the minima, and the median ratio of alternating serial / parallel pairs.
Compile / jit time = first call minus the best later call. Times are minima over repeats
(the machine this was written on is shared).
"""

from __future__ import annotations

import os

# one thread everywhere, before numpy / numba / jax are imported
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_name] = "1"
os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") +
                           " --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1").strip()

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

import geardyn  # noqa: E402
from geardyn.integrate import run_fixed  # noqa: E402
from geardyn.model.states import initial_state  # noqa: E402

N_STEPS = 64
PERIODS = 200
SWEEP_PERIODS = 200 + 64
OMEGA_RANGE = (0.5, 2.5)
AGREE = 1e-10   # RK4 against RK4 on the same equations, members that never leave contact


def setup(members: int):
    system = geardyn.load("single-pair")
    cs = system.compile("reduced")
    omegas = np.linspace(*OMEGA_RANGE, members)
    columns = np.repeat(cs.column[:, None], members, axis=1)
    columns[cs.layout.omega] = omegas
    y0 = initial_state(system, "reduced")
    states = np.repeat(y0[:, None], members, axis=1)
    return cs, np.ascontiguousarray(columns), np.ascontiguousarray(states), omegas


CPU = {}   # best process (CPU) time of the last timed() call, all threads of this process


def timed(fn, repeats: int) -> tuple[float, float, object]:
    """(first call, best later call, last result) in wall seconds; CPU["last"] = best CPU seconds."""
    t = time.perf_counter()
    out = fn()
    first = time.perf_counter() - t
    best = best_cpu = math.inf
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    CPU["last"] = best_cpu
    return first, best, out


# ------------------------------------------------------------------ the peers
def numba_peers():
    """Hand-written numba RK4: all members in one loop, and a plain one-trajectory loop."""
    import numba

    @numba.njit(cache=False, fastmath=False)
    def ensemble(par, state, periods, n_steps):
        # p rows: omega, km, cm, gm, eps, te, pc, ps, F (see the generated source)
        M = state.shape[1]
        x = state[0].copy()
        v = state[1].copy()
        cos_t = np.empty((n_steps, 3))
        sin_t = np.empty((n_steps, 3))
        for k in range(n_steps):
            for j, c in enumerate((0.0, 0.5, 1.0)):
                cos_t[k, j] = math.cos(2 * math.pi * (k + c) / n_steps)
                sin_t[k, j] = math.sin(2 * math.pi * (k + c) / n_steps)
        for m in range(M):
            om, km, cm, gm, eps, te, pc, ps, F = (par[0, m], par[1, m], par[2, m], par[3, m], par[4, m],
                                                  par[5, m], par[6, m], par[7, m], par[8, m])
            h = 2 * math.pi / (om * n_steps)
            tw = te * om * om
            xm, vm = x[m], v[m]
            for _ in range(periods):
                for k in range(n_steps):
                    c1 = cos_t[k, 0] * pc - sin_t[k, 0] * ps
                    c2 = cos_t[k, 1] * pc - sin_t[k, 1] * ps
                    c3 = cos_t[k, 2] * pc - sin_t[k, 2] * ps
                    d = xm - min(max(xm, -gm), gm)
                    k1x, k1v = vm, F - km * (1.0 + eps * c1) * d - cm * vm + tw * c1
                    xs, vs = xm + 0.5 * h * k1x, vm + 0.5 * h * k1v
                    d = xs - min(max(xs, -gm), gm)
                    k2x, k2v = vs, F - km * (1.0 + eps * c2) * d - cm * vs + tw * c2
                    xs, vs = xm + 0.5 * h * k2x, vm + 0.5 * h * k2v
                    d = xs - min(max(xs, -gm), gm)
                    k3x, k3v = vs, F - km * (1.0 + eps * c2) * d - cm * vs + tw * c2
                    xs, vs = xm + h * k3x, vm + h * k3v
                    d = xs - min(max(xs, -gm), gm)
                    k4x, k4v = vs, F - km * (1.0 + eps * c3) * d - cm * vs + tw * c3
                    xm += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
                    vm += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            x[m], v[m] = xm, vm
        return np.stack((x, v))

    return ensemble


def diffrax_peer():
    import jax

    jax.config.update("jax_enable_x64", True)
    import diffrax
    import jax.numpy as jnp

    class RK4(diffrax.AbstractERK):
        """Classic RK4 (diffrax ships no RK4 tableau; b_error zero: fixed steps only)."""

        tableau = diffrax.ButcherTableau(
            c=np.array([0.5, 0.5, 1.0]), b_sol=np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]),
            b_error=np.zeros(4), a_lower=(np.array([0.5]), np.array([0.0, 0.5]), np.array([0.0, 0.0, 1.0])))
        interpolation_cls = diffrax.ThirdOrderHermitePolynomialInterpolation.from_k

        def order(self, terms):
            return 4

    def field(t, y, p):
        om, km, cm, gm, eps, te, pc, ps, F = p
        c = jnp.cos(om * t) * pc - jnp.sin(om * t) * ps
        x, v = y[0], y[1]
        d = x - jnp.clip(x, -gm, gm)
        return jnp.stack((v, F - km * (1.0 + eps * c) * d - cm * v + te * om * om * c))

    term, solver = diffrax.ODETerm(field), RK4()

    def one(p, y0, periods):
        T = 2 * jnp.pi / p[0]
        sol = diffrax.diffeqsolve(term, solver, t0=0.0, t1=periods * T, dt0=T / N_STEPS, y0=y0, args=p,
                                  stepsize_controller=diffrax.ConstantStepSize(),
                                  saveat=diffrax.SaveAt(t1=True), max_steps=periods * N_STEPS + 8)
        return sol.ys[-1]

    def make(periods):
        fn = jax.jit(jax.vmap(lambda p, y0: one(p, y0, periods), in_axes=(1, 1), out_axes=1))
        return lambda par, state: np.asarray(jax.block_until_ready(fn(jnp.asarray(par), jnp.asarray(state))))

    return make


def pynamicalsys_peer():
    """pynamicalsys: evolve_system (njit RK4, final state only) once per member.

    Its ensemble_trajectories shares one parameter vector across members, records every
    step and spreads members over processes (joblib), so it cannot do this work.
    """
    import numba
    from pynamicalsys.continuous_time.step import evolve_system
    from pynamicalsys.continuous_time.step_methods import rk4_step_wrapped

    @numba.njit
    def field(t, u, p):
        om, km, cm, gm, eps, te, pc, ps, F = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]
        c = math.cos(om * t) * pc - math.sin(om * t) * ps
        d = u[0] - min(max(u[0], -gm), gm)
        out = np.empty(2)
        out[0] = u[1]
        out[1] = F - km * (1.0 + eps * c) * d - cm * u[1] + te * om * om * c
        return out

    def run(par, state, periods):
        out = np.empty_like(state)
        for m in range(state.shape[1]):
            p = np.ascontiguousarray(par[:, m])
            T = 2 * math.pi / p[0]
            out[:, m] = evolve_system(np.ascontiguousarray(state[:, m]), p, periods * T, field,
                                      time_step=T / N_STEPS, integrator=rk4_step_wrapped)
        return out

    return run


def scipy_peer(cs):
    from scipy.integrate import solve_ivp

    def run(par, state, periods, rtol=1e-8, atol=1e-10):
        out, nsteps = np.empty_like(state), 0
        for m in range(state.shape[1]):
            om, km, cm, gm, eps, te, pc, ps, F = par[:, m]

            def f(t, y):
                c = math.cos(om * t) * pc - math.sin(om * t) * ps
                d = y[0] - min(max(y[0], -gm), gm)
                return [y[1], F - km * (1.0 + eps * c) * d - cm * y[1] + te * om * om * c]

            sol = solve_ivp(f, (0.0, periods * 2 * math.pi / om), state[:, m], method="RK45", rtol=rtol, atol=atol)
            out[:, m] = sol.y[:, -1]
            nsteps += sol.t.size - 1
        return out, nsteps

    return run


# ------------------------------------------------------------------ checks and table
def contact_check_set(cs, members: int = 64):
    """Members that never leave contact: the single pair with a tenth of its excitation,
    started at its static equilibrium x = b + F / k (kept only if geardyn's extremes say
    the mesh never re-enters the gap). With no clearance crossing there is no chaos, and
    two RK4 codes on the same equations must agree to round-off growth, ~1e-10.
    (At the preset's own excitation every omega in OMEGA_RANGE separates.)"""
    cs_, columns, states, _ = setup(members)
    lay = cs.layout
    for name in ("te_amplitude", "mesh_variation"):
        columns[lay.block(name)] *= 0.1
    gap, k, F = columns[lay.block("mesh_gap")][0], columns[lay.block("mesh_stiffness")][0], columns[lay.block("force")][0]
    states[0] = gap + F / k
    run = run_fixed(cs, columns, states, PERIODS, N_STEPS, extremes=True)
    calm = (run.mesh_x_min[0] > gap) | (run.mesh_x_max[0] < -gap)
    columns, states = np.ascontiguousarray(columns[:, calm]), np.ascontiguousarray(states[:, calm])
    return columns, states, run.state[:, calm]


def check(name, check_set, peer, log):
    """Max |final state - geardyn| over the contact-keeping members, after PERIODS periods."""
    columns, states, reference = check_set
    diff = float(np.abs(np.asarray(peer(columns, states)) - reference).max())
    verdict = "agree" if diff <= AGREE else f"DIFFER (> {AGREE:g})"
    log(f"  {name}: max |final state - geardyn| over {states.shape[1]} contact-keeping members, "
        f"{PERIODS} periods = {diff:.2e} ({verdict})")
    return f"{diff:.1e} (check set)"


def spread(name, reference, other, log):
    diff = float(np.abs(reference - other).max())
    log(f"  {name}: max |final state - geardyn| over the timed members (they separate) = {diff:.2e}")
    return f"{diff:.1e} (timed members)"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats after the first call (minimum kept)")
    ap.add_argument("--scipy-members", type=int, default=3)
    args = ap.parse_args(argv)
    R = args.repeats
    log = lambda msg: print(msg, flush=True)  # noqa: E731
    rows = []   # work, code, wall, cpu, compile s, agreement

    def per_step(members, periods):
        return lambda seconds: 1e9 * seconds / (members * periods * N_STEPS)

    def add(work, code, first, best, scale, agreement):
        rows.append((work, code, scale(best), scale(CPU["last"]), None if first is None else first - best,
                     agreement))

    log(f"load average {os.getloadavg()}, {os.cpu_count()} cores")
    M = 256
    work = f"ensemble {M} x {PERIODS} (ns/step)"
    ens = per_step(M, PERIODS)
    cs, columns, states, omegas = setup(M)
    t = time.perf_counter()
    reference = run_fixed(cs, columns, states, PERIODS, N_STEPS).state
    geardyn_first = time.perf_counter() - t   # loads (or compiles) the specialised kernel
    check_set = contact_check_set(cs)
    log(f"{work}; agreement checked on {check_set[1].shape[1]} contact-keeping members (tolerance {AGREE:g})")

    # 1. ensemble
    first, best, _ = timed(lambda: run_fixed(cs, columns, states, PERIODS, N_STEPS), R)
    add(work, "geardyn run_fixed", geardyn_first, best, ens, "reference")
    numba_ensemble = numba_peers()
    first, best, out = timed(lambda: numba_ensemble(columns, states, PERIODS, N_STEPS), R)
    spread("numba loop", reference, out, log)
    add(work, "hand-written numba loop", first, best, ens,
        check("numba loop", check_set, lambda c, y: numba_ensemble(c, y, PERIODS, N_STEPS), log))
    make_diffrax = None
    try:
        make_diffrax = diffrax_peer()
    except ImportError as exc:
        log(f"  diffrax skipped (pip install '.[peers]'): {exc}")
        rows.append((work, "diffrax", "not installed", None, None, None))
    if make_diffrax is not None:
        fn = make_diffrax(PERIODS)
        first, best, out = timed(lambda: fn(columns, states), R)
        spread("diffrax", reference, out, log)
        add(work, "diffrax jit+vmap", first, best, ens, check("diffrax", check_set, fn, log))
    try:
        pyn = pynamicalsys_peer()
    except ImportError as exc:
        log(f"  pynamicalsys skipped (pip install '.[peers]'): {exc}")
        pyn = None
        rows.append((work, "pynamicalsys", "not installed", None, None, None))
    if pyn is not None:
        first, best, out = timed(lambda: pyn(columns, states, PERIODS), max(1, R // 2))
        spread("pynamicalsys", reference, out, log)
        add(work, "pynamicalsys evolve_system, member by member", first, best, ens,
            check("pynamicalsys", check_set, lambda c, y: pyn(c, y, PERIODS), log))
    scipy_run = scipy_peer(cs)
    pick = np.linspace(0, check_set[1].shape[1] - 1, args.scipy_members).astype(int)
    sub_par, sub_state = np.ascontiguousarray(check_set[0][:, pick]), np.ascontiguousarray(check_set[1][:, pick])
    first, best, (out, nsteps) = timed(lambda: scipy_run(sub_par, sub_state, PERIODS), 1)
    d = float(np.abs(out - check_set[2][:, pick]).max())
    log(f"  SciPy RK45 (rtol 1e-8, atol 1e-10), contact-keeping members: max |final state - geardyn| = {d:.2e} "
        f"(a different method: the two methods' errors, not agreement); {nsteps} RK45 steps for {len(pick)} "
        f"members, {len(pick) * PERIODS * N_STEPS} RK4 steps")
    add(work, f"SciPy solve_ivp RK45 rtol 1e-8, {len(pick)} members (per RK4 step)", None, best,
        per_step(len(pick), PERIODS), f"{d:.1e} (check set, RK45 vs RK4)")

    # 2. one trajectory
    work = "one trajectory, M = 1 (ns/step)"
    one = per_step(1, PERIODS)
    one_col, one_state = columns[:, [M - 1]].copy(), states[:, [M - 1]].copy()
    first, best, out = timed(lambda: run_fixed(cs, one_col, one_state, PERIODS, N_STEPS), 3 * R)
    add(work, "geardyn run_fixed", None, best, one, "reference")
    ref1 = out.state
    first, best, out = timed(lambda: numba_ensemble(one_col, one_state, PERIODS, N_STEPS), 3 * R)
    add(work, "plain numba loop", None, best, one, spread("numba loop, M = 1", ref1, out, log))

    # 3. and 4. the 301-point sweep as one plain ensemble
    M3 = 301
    work = f"sweep {M3} x ({PERIODS} + 64) (s)"
    seconds = lambda x: x  # noqa: E731
    cs, columns3, states3, _ = setup(M3)
    _, serial, ref3 = timed(lambda: run_fixed(cs, columns3, states3, SWEEP_PERIODS, N_STEPS), R)
    add(work, "geardyn run_fixed serial", None, serial, seconds, "reference")
    _, parallel, out = timed(lambda: run_fixed(cs, columns3, states3, SWEEP_PERIODS, N_STEPS, parallel=True), R)
    ref3 = ref3.state
    same = bool(np.array_equal(out.state, ref3))
    add(work, "geardyn run_fixed parallel=True", None, parallel, seconds, "bit-identical" if same else "DIFFERS")
    if make_diffrax is not None:
        fn = make_diffrax(SWEEP_PERIODS)
        first, best, out = timed(lambda: fn(columns3, states3), R)
        add(work, "diffrax jit+vmap", first, best, seconds,
            spread(f"diffrax sweep, {SWEEP_PERIODS} periods", ref3, out, log))
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    rows.append((f"second thread, {M3} members", "geardyn serial / parallel wall time, the minima",
                 f"{serial / parallel:.2f}x", None, None, f"{cores} cores"))
    # the host's speed drifts within seconds: serial and parallel timed in alternation, the
    # ratio of each pair, so that both sides of a ratio see the same minute
    pairs = []
    for _ in range(max(10, 4 * R)):
        t = time.perf_counter()
        run_fixed(cs, columns3, states3, SWEEP_PERIODS, N_STEPS)
        alone = time.perf_counter() - t
        t = time.perf_counter()
        run_fixed(cs, columns3, states3, SWEEP_PERIODS, N_STEPS, parallel=True)
        pairs.append(alone / (time.perf_counter() - t))
    rows.append((f"second thread, {M3} members", f"median of {len(pairs)} alternating serial / parallel pairs",
                 f"{np.median(pairs):.2f}x", None, None, f"quartiles {np.percentile(pairs, 25):.2f}-"
                 f"{np.percentile(pairs, 75):.2f}x"))

    render(rows)
    log(f"load average after: {os.getloadavg()}")


def render(rows):
    def fmt(value):
        if value is None:
            return ""
        if isinstance(value, str):
            return value
        return f"{value:.3g}" if value < 100 else f"{value:,.0f}"

    header = ("work", "code", "wall (best)", "CPU (best)", "compile/jit s", "max abs final state - geardyn")
    body = [(w, c, fmt(v), fmt(u), "" if j is None else f"{j:.2f}", a or "") for w, c, v, u, j, a in rows]
    try:
        from rich.console import Console
        from rich.table import Table

        table = Table(title="geardyn against the peers: single pair, RK4, 64 steps/period, float64, one thread")
        for name in header:
            table.add_column(name)
        for row in body:
            table.add_row(*row)
        Console(width=170).print(table)
    except ImportError:
        pass
    # the same table in markdown, for benchmarks/README.md
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for row in body:
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
