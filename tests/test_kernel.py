"""The integration core: generated equations, one stepper, observers, tangents, status.

- The generated right-hand side, Jacobian-vector product and observed mesh quantities
  equal an independent numpy model (tests/oracle.py) for three gear trains, both forms.
- A member's numbers do not depend on the grouping (alone, in an ensemble, split over
  threads), for fixed and adaptive steps, bit for bit on every output.
- They agree with the kernel before the rewrite (tests/data) to the rounding of a
  different order of operations.
- Crossing times converge at the method's order where the motion is smooth; refined
  K_v peaks beat sampled maxima; the monodromy matrix equals central finite differences
  of the flow; extremes match a dense sampling; a diverging member is reported.
"""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import geardyn
from geardyn.analysis.simulate import initial_state
from geardyn.integrate import (STATUS_DIVERGED, STATUS_OK, default_tangent, kernel, equations, run_adaptive,
                               run_fixed)
from geardyn.errors import GeardynInputError
from oracle import NumpyModel

DATA = Path(__file__).parent / "data" / "fixed_kernel_reference.npz"
IDLER = Path(__file__).parents[1] / "docs" / "examples" / "three-gear-idler.toml"
SYSTEMS = {"locomotive": "locomotive", "single-pair": "single-pair", "three-gear-idler": str(IDLER)}


def ensemble(form: str, omega: float, M: int, spread: float = 1.0):
    """M different members of the locomotive: omega, backlash, stiffness variation, state."""
    base = geardyn.load("locomotive")
    columns, states = [], []
    for m in range(M):
        s = base.with_params(omega=omega * (1 + 0.004 * spread * m), b=1.0 - 0.015 * spread * m,
                             k_a=0.2 + 0.004 * spread * m)
        cs = s.compile(form)
        columns.append(cs.column)
        y = initial_state(s, form)
        states.append(y + 0.03 * spread * m * np.cos(np.arange(y.size) * 0.7 + m))
    return cs, np.ascontiguousarray(np.stack(columns, axis=1)), np.stack(states, axis=1)


@pytest.mark.parametrize("name", sorted(SYSTEMS))
@pytest.mark.parametrize("form", ["full", "reduced"])
def test_generated_equations_equal_the_numpy_oracle(name, form):
    system = geardyn.load(SYSTEMS[name]).with_params(omega=0.83)
    cs = system.compile(form)
    module, eq = kernel(cs), equations(cs)
    oracle = NumpyModel(cs)
    rng = np.random.default_rng(11)
    n = 2 * cs.n_coord
    nm, nb = cs.n_mesh, len(cs.bearing_coord)
    for _ in range(25):
        y = initial_state(system, form) + rng.normal(size=n) * 2.0
        w = rng.normal(size=n)
        tau = rng.uniform(0, 40)
        cw, sw = math.cos(0.83 * tau), math.sin(0.83 * tau)
        dz, dw, obs, engaged = np.empty(n), np.empty(n), np.empty(3 * nm + 2 * nb), np.empty(nm + nb)
        module.rhs(y, dz, cw, sw, cs.column, eq.coefficients)
        module.engagement(y, cw, sw, cs.column, eq.coefficients, engaged)
        module.jvp(w, dw, engaged, cw, sw, cs.column, eq.coefficients)
        module.observe(y, cw, sw, cs.column, eq.coefficients, obs)
        np.testing.assert_allclose(dz, oracle(tau, y), rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(dw, oracle.jacobian(tau, y) @ w, rtol=1e-11, atol=1e-11)
        x, v, kv = oracle.mesh(tau, y)
        assert np.array_equal(engaged, np.concatenate([np.abs(x) > oracle.gm, np.abs(y[cs.bearing_coord]) > oracle.gb]))
        np.testing.assert_allclose(obs[:nm], x, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(obs[nm:2 * nm], v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(obs[2 * nm:3 * nm], kv, rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(obs[3 * nm:3 * nm + nb], y[cs.bearing_coord], rtol=0, atol=0)


def test_one_kernel_per_sparsity_pattern():
    """Masses change coefficients, not the pattern: the same compiled kernel serves both."""
    base = geardyn.load("locomotive")
    a = base.compile("reduced")
    b = geardyn.load("locomotive", omega=0.5).with_params(b=0.4).compile("reduced")
    assert equations(a).key == equations(b).key
    assert kernel(a) is kernel(b)
    idler = geardyn.load(str(IDLER)).compile("reduced")
    assert equations(idler).key != equations(a).key


OUTPUTS = ("state", "tangent", "tau_end", "section_x", "section_v", "impacts_drive", "impacts_back", "kv_max",
           "kv_min", "log_growth", "series_tau", "series_x", "series_v", "series_kv", "status")


def assert_member_equal(one, full, m):
    for name in OUTPUTS:
        a, b = getattr(one, name), getattr(full, name)
        if a is None:
            assert b is None, name
            continue
        assert np.array_equal(a[..., 0], b[..., m], equal_nan=True), name
        if a.dtype.kind == "f":
            assert np.array_equal(np.signbit(a[..., 0]), np.signbit(b[..., m])), name
    assert (0 in one.crossings) == (m in full.crossings)
    for key, value in one.crossings.get(0, {}).items():
        assert np.array_equal(value, full.crossings[m][key]), key


@pytest.mark.parametrize("form", ["reduced", "full"])
@pytest.mark.parametrize("path", ["rk4", "rk38", "dopri5"])
def test_a_member_does_not_depend_on_the_grouping(form, path):
    # 2 members: the scalar path throughout (fewer than LANE_MIN_TANGENT); the block path has its own test
    assert geardyn.integrate.LANE_MIN_TANGENT > 2
    cs, columns, states = ensemble(form, 1.05, 2)
    if path == "dopri5":
        run = lambda c, s, **kw: run_adaptive(cs, c, s, 3, samples_per_period=16, crossing_capacity=300,
                                              with_tangent=True, **kw)
    else:
        run = lambda c, s, **kw: run_fixed(cs, c, s, 4, 64, method=path, with_tangent=True, series_stride=4,
                                           crossing_capacity=300, **kw)
    serial = run(columns, states)
    threaded = run(columns, states, parallel=True)
    assert serial.crossings[0]["tau"].size > 0 and np.isfinite(serial.state).all()
    for m in range(columns.shape[1]):
        assert_member_equal(run(columns[:, [m]], states[:, [m]]), serial, m)
        assert_member_equal(run(columns[:, [m]], states[:, [m]]), threaded, m)


def test_task_bounds_cut_whole_blocks_and_cover_every_member():
    from geardyn.integrate import LANES, MIN_TASK, TASKS_PER_THREAD, task_bounds
    for members in (1, 7, 8, 9, 21, 64, 301, 10_000):
        for threads, in_blocks in ((1, True), (2, True), (2, False), (3, False)):
            bounds = task_bounds(members, threads, MIN_TASK, in_blocks)
            sizes = np.diff(bounds)
            assert bounds[0] == 0 and bounds[-1] == members and (sizes > 0).all(), (members, threads)
            assert len(sizes) <= max(1, TASKS_PER_THREAD * threads)
            if threads == 1:
                assert len(sizes) == 1
            elif in_blocks:
                assert (bounds[1:-1] % LANES == 0).all()
            elif len(sizes) > 1:
                assert (sizes[:-1] >= MIN_TASK).all()
    # 301 members on two threads: more tasks than threads (a core that finishes early takes the next)
    assert len(task_bounds(301, 2, MIN_TASK, True)) - 1 == TASKS_PER_THREAD * 2
    # ... the larger tasks first: 19 blocks in 16 tasks are 3 of two blocks, then 13 of one (the
    # last one partial), so no core is left with a two-block task while the other idles
    sizes = np.diff(task_bounds(301, 2, MIN_TASK, True)).tolist()
    assert sizes == [2 * LANES] * 3 + [LANES] * 12 + [301 - 18 * LANES]
    # the member loop's units of MIN_TASK members: 19 units (the last of 3) in 16 tasks
    assert np.diff(task_bounds(18 * MIN_TASK + 3, 2, MIN_TASK, False)).tolist() == \
        [2 * MIN_TASK] * 3 + [MIN_TASK] * 12 + [3]


def test_every_scratch_array_starts_on_a_cache_line():
    """The kernels' workspaces and blocks come from aligned_zeros: zeros of the asked shape
    and type whose first element (if any) sits on a 64-byte boundary (numpy's small arrays are
    16-byte aligned, and a lane loop over a buffer 8 or 16 bytes past a 32-byte boundary
    ran 10 % slower); a run on each path leaves only such arrays in its thread's cache."""
    from geardyn import integrate

    for shape, dtype in ((7, np.int64), ((3, 5), float), ((0, 24), float), (16, np.bool_)):
        a = integrate.aligned_zeros(shape, dtype)
        assert a.size == 0 or a.ctypes.data % integrate.ALIGNMENT == 0     # (an empty one has no first element)
        assert a.shape == np.zeros(shape).shape and a.dtype == np.dtype(dtype) and not a.any()
        assert a.flags.c_contiguous and a.flags.writeable
    cs, columns, states = ensemble("reduced", 1.05, 20)
    integrate._local.workspaces = {}
    run_fixed(cs, columns, states.copy(), 1, 64, with_tangent=True)           # blocks
    run_fixed(cs, columns[:, :1], states[:, :1].copy(), 1, 64)               # the member loop
    scratch = [a for ws in integrate._local.workspaces.values() for a in ws if isinstance(a, np.ndarray)]
    assert len(integrate._local.workspaces) == 3 and len(scratch) > 40
    assert all(a.ctypes.data % integrate.ALIGNMENT == 0 for a in scratch if a.size)


@pytest.mark.parametrize("path", ["blocks", "scalar"])
def test_a_run_cut_into_many_tasks_gives_the_serial_numbers(path, monkeypatch):
    """40 members on threads, cut into more tasks than threads (whole blocks, or on the
    scalar path tasks of 4 members), equal the serial run bit for bit on every output."""
    if path == "scalar":
        _scalar_only(monkeypatch)
    cs, columns, states = ensemble("reduced", 1.05, 40, spread=0.7)
    run = lambda **kw: run_fixed(cs, columns, states, 3, 64, with_tangent=True, series_stride=4,
                                 crossing_capacity=200, **kw)
    threaded, serial = run(parallel=True), run()
    assert sum(len(serial.crossings[m]["tau"]) for m in range(40)) > 3
    for m in range(40):
        assert_member_equal(_member(serial, m), threaded, m)


def _member(run, m):
    """Member m of a run as a run of one member (the arrays' last axis cut to [m])."""
    arrays = {name: None if getattr(run, name) is None else getattr(run, name)[..., [m]] for name in OUTPUTS}
    return SimpleNamespace(**arrays, crossings={0: run.crossings[m]} if m in run.crossings else {})


def _scalar_only(monkeypatch):
    monkeypatch.setattr(geardyn.integrate, "LANE_MIN", 10**9)
    monkeypatch.setattr(geardyn.integrate, "LANE_MIN_TANGENT", 10**9)
    monkeypatch.setattr(geardyn.integrate, "LANE_MIN_ALL_LANES", 10**9)
    monkeypatch.setattr(geardyn.integrate, "LANE_MIN_ALL_LANES_TANGENT", 10**9)


@pytest.mark.parametrize("train, form, method, tangent", [("locomotive", "reduced", "rk4", False),
                                                          ("locomotive", "reduced", "rk38", True),
                                                          ("three-gear-idler", "full", "rk4", True),
                                                          # its block entry inlines its step, scan and observing
                                                          ("single-pair", "reduced", "rk4", False)])
def test_the_block_path_gives_the_scalar_numbers_bit_for_bit(train, form, method, tangent, monkeypatch):
    """24 members (a block of 16 and a partial one of 8) in lane form against each member
    on the scalar path: states, sections, impacts, K_v extremes (refined peaks included),
    series, crossings, statistics, and with the tangent its vector and Lyapunov samples,
    serial and on two threads; one member diverges. With a crossing buffer the block
    hands a crossing lane to `record_crossings`; without one its scan counts the impacts
    of both flanks itself. Both fixed-step tableaux, both forms, three gear trains (each
    case compiles one block entry: the cases share the scalar entries the other tests
    compile)."""
    M = 24
    if train == "locomotive":
        cs, columns, states = ensemble(form, 1.05, M, spread=2.6)
    else:
        base = geardyn.load(SYSTEMS[train])
        cs = base.compile(form)
        columns = np.repeat(cs.column[:, None], M, axis=1)
        columns[cs.layout.omega] = np.linspace(0.6, 1.6, M)
        states = np.repeat(initial_state(base, form)[:, None], M, axis=1)
    if train == "locomotive":
        columns[cs.layout.omega, 19] = 0.05    # 64 steps a period resolve nothing: it diverges
    else:
        states[0, 19] = 5e6                    # past the divergence bound from the start
    assert geardyn.integrate.LANE_MIN <= M - 16 and geardyn.integrate.LANE_MIN_TANGENT <= M - 16
    run = lambda c, s, capacity=200, **kw: run_fixed(cs, c, s, 5, 64, method=method, series_stride=3,
                                                     crossing_capacity=capacity, with_tangent=tangent, **kw)
    block, threaded, counted = run(columns, states), run(columns, states, parallel=True), run(columns, states, 0)
    assert block.status[19] == STATUS_DIVERGED and (np.delete(block.status, 19) == STATUS_OK).all()
    assert sum(len(block.crossings[m]["tau"]) for m in range(M)) > 3
    assert block.impacts_drive.sum() > 0 and block.impacts_back.sum() > 0
    assert np.isfinite(block.kv_max[:, :, :19]).all() and (block.kv_max[:, :, :19] > 0).any()
    assert (np.abs(block.log_growth[:, :19]) > 0).all() == tangent
    _scalar_only(monkeypatch)
    scalar = run(columns, states)
    for m in range(M):
        assert_member_equal(run(columns[:, [m]], states[:, [m]]), block, m)
        assert_member_equal(run(columns[:, [m]], states[:, [m]]), threaded, m)
        assert_member_equal(run(columns[:, [m]], states[:, [m]], 0), counted, m)
    for key in scalar.stats:
        assert np.array_equal(scalar.stats[key], block.stats[key]), key


def test_a_short_remainder_of_a_block_run_takes_the_member_loop(monkeypatch):
    """A block-path task of 16 q + r members runs a last r < LANE_MIN on the member loop:
    every member is computed, as on the scalar path."""
    from geardyn.integrate import LANE_MIN, LANES, block_split

    assert [block_split(n, LANE_MIN) for n in (LANE_MIN, 16, 17, 16 + LANE_MIN - 1, 16 + LANE_MIN)] == \
        [LANE_MIN, 16, 16, 16, 16 + LANE_MIN]
    cs, columns, states = ensemble("reduced", 1.05, LANES + LANE_MIN - 1, spread=2.6)
    calls = []
    kernel_module = kernel(cs)
    for name in ("integrate_blocks_rk4", "integrate_members_rk4"):
        entry = getattr(kernel_module, name)
        monkeypatch.setattr(kernel_module, name, lambda *a, _e=entry, _n=name: (calls.append((_n, a[-2], a[-1])), _e(*a)))
    mixed = run_fixed(cs, columns, states, 3, 64)
    assert calls == [("integrate_blocks_rk4", 0, LANES), ("integrate_members_rk4", LANES, LANES + LANE_MIN - 1)]
    monkeypatch.undo()
    _scalar_only(monkeypatch)
    for m in range(LANES + LANE_MIN - 1):
        assert_member_equal(run_fixed(cs, columns[:, [m]], states[:, [m]], 3, 64), mixed, m)


def test_a_settling_run_stops_each_member_alike_on_both_paths(monkeypatch):
    """run_fixed(settle=...): members whose sigma_n points repeat stop at a chunk's end, the
    others run on; 21 members on the block path equal each member on the scalar path bit for
    bit (states, sections, K_v, statistics with the periods found), one member diverging."""
    from geardyn.integrate import Settle

    cs, columns, states = ensemble("reduced", 1.05, 21, spread=3.0)
    columns[cs.layout.omega, 19] = 0.05                   # diverges in its first period
    # a tolerance some members meet after 4 or 6 periods (their last three sigma_n points
    # within 0.45 of each other), one at the run's end (8), the others never
    settle = Settle(chunk=2, first=4, max_period=1, tolerance=0.45, compared=2)
    run = lambda c, s: run_fixed(cs, c, s, 8, 64, crossing_capacity=100, settle=settle)
    block = run(columns, states)
    periods = block.stats["accepted"] // 64
    assert block.status[19] == STATUS_DIVERGED
    stopped = (block.stats["settled"] > 0) & (periods < 8)
    assert stopped.any() and (periods[block.status == STATUS_OK] == 8).any()
    assert set(periods[stopped]) == {4, 6} and ((block.stats["settled"] > 0) & (periods == 8)).any()
    assert np.isnan(block.section_x[periods[stopped].max() + 1:, :, stopped]).all()   # nothing after the stop
    _scalar_only(monkeypatch)
    for m in range(21):
        one = run(columns[:, [m]], states[:, [m]])
        assert_member_equal(one, block, m)
        for key in block.stats:
            assert np.array_equal(one.stats[key][0], block.stats[key][m]), (key, m)


@pytest.mark.parametrize("tangent", [False, True])
def test_a_period_count_per_member_gives_each_member_a_run_of_its_own_count(tangent, monkeypatch):
    """run_fixed with one period count per member: 18 members of 1 to 9 periods, on the
    block path, each equal bit for bit to that member alone on the scalar path with its own
    count (states, sections, impacts, K_v with its refined peaks, tangent growth, crossings,
    statistics and end time); fields past a member's count keep their initial values."""
    cs, columns, states = ensemble("reduced", 1.05, 18, spread=3.0)
    periods = np.array([9, 3, 1, 7, 9, 2, 5, 8, 4, 6, 9, 1, 3, 7, 2, 8, 5, 6])
    run = lambda c, s, P: run_fixed(cs, c, s, P, 64, with_tangent=tangent, crossing_capacity=100)
    merged = run(columns, states, periods)
    assert merged.section_x.shape[0] == 10 and merged.kv_max.shape[0] == 9
    _scalar_only(monkeypatch)
    for m in range(18):
        P = int(periods[m])
        one = run(columns[:, [m]], states[:, [m]], P)
        per_period = {"section_x": P + 1, "section_v": P + 1, "impacts_drive": P, "impacts_back": P,
                      "kv_max": P, "kv_min": P, "log_growth": P}
        window = SimpleNamespace(crossings=merged.crossings, **{
            name: getattr(merged, name)[:per_period[name]] if name in per_period else getattr(merged, name)
            for name in OUTPUTS})
        assert_member_equal(one, window, m)
        assert np.isnan(merged.section_x[P + 1:, :, m]).all() and np.isinf(merged.kv_max[P:, :, m]).all()
        assert one.tau_end[0] == merged.tau_end[m]
        for key in merged.stats:
            assert np.array_equal(one.stats[key][0], merged.stats[key][m]), (key, m)
    with pytest.raises(GeardynInputError, match="n_periods"):
        run(columns, states, np.maximum(periods - 1, 0))


def run_reference_case():
    """The case stored in tests/data: 5 members, 8 periods with a tangent, then 4 more with
    series and crossings, restarted from the first run's state."""
    cs, columns, states = ensemble("reduced", 1.05, 5, spread=4.0)
    n, T = 64, 2 * math.pi / columns[0]
    first = run_fixed(cs, columns, states, 8, n, with_tangent=True)
    second = run_fixed(cs, columns, first.state, 4, n, tau0=8 * T, tangent=first.tangent, with_tangent=True,
                       series_stride=2, crossing_capacity=100)
    out = {}
    for tag, run in (("a", first), ("b", second)):
        for name in ("state", "tangent", "section_x", "section_v", "impacts_drive", "impacts_back", "kv_max",
                     "kv_min", "log_growth", "series_x", "series_v", "series_kv"):
            if getattr(run, name) is not None:
                out[f"{tag}_{name}"] = getattr(run, name)
        for m, crossings in run.crossings.items():
            for key, value in crossings.items():
                out[f"{tag}_c{m}_{key}"] = np.asarray(value)
    return out


def test_agrees_with_the_stored_snapshot():
    """tests/data was regenerated by this core. Against the kernels before it, the largest
    changes were 1.6e-13 in states, sections, tangents, series and crossing times and
    velocities (another order of operations), and in the K_v extremes, where a period's
    extremes now include the sample at its end (closed periods, as the adaptive kernel
    had them): 0.041 on one period of the 5 members."""
    ref = np.load(DATA)
    out = run_reference_case()
    assert sorted(out) == sorted(ref.files)
    for name in ref.files:
        if ref[name].dtype.kind in "iub":
            assert np.array_equal(out[name], ref[name]), name
        else:
            np.testing.assert_allclose(out[name], ref[name], rtol=1e-12, atol=1e-13, err_msg=name)


def test_crossing_times_converge_at_fourth_order(locomotive):
    """With zero clearances the surfaces x = +-0 are crossed by a smooth motion (the
    time-varying stiffness kept), and RK4 with its Hermite extension gives O(h^4)."""
    s = locomotive.with_params(omega=1.05, b=0, b_1=0, b_2=0, b_3=0, b_4=0)
    cs = s.compile("reduced")
    column = cs.column[:, None]
    y = run_fixed(cs, column, initial_state(s, "reduced")[:, None], 40, 512).state
    T = 2 * math.pi / 1.05
    runs = {n: run_fixed(cs, column, y, 2, n, crossing_capacity=100).crossings[0] for n in (64, 128, 256, 4096)}
    fine = runs[4096]
    assert len(fine["tau"]) >= 8
    errors = []
    for n in (64, 128, 256):
        c = runs[n]
        for key in ("mesh", "side", "direction"):
            assert np.array_equal(c[key], fine[key])
        errors.append(np.abs(c["tau"] - fine["tau"]).max())
    for n, error in zip((64, 128, 256), errors):
        assert error < 2.0 * (T / n) ** 4
    for coarse, finer in zip(errors, errors[1:]):
        assert 12 < coarse / finer < 20                   # 16 for fourth order


@pytest.mark.parametrize("members", [1, geardyn.integrate.LANE_MIN])
def test_crossings_are_roots_of_the_step_cubic_found_in_few_evaluations(locomotive, members):
    """A kept crossing of a fixed-step run is a root of its step's cubic Hermite
    interpolant of x - level (the step ends' x and h v from a series of every step; the
    root from numpy's polynomial roots), found by Newton inside the Illinois bracket in
    about 3 evaluations (Illinois alone took 5.6). Without a buffer nothing is placed:
    the evaluations are exactly the steps', and the impact counts and states are the
    same. One member takes the scalar path, LANE_MIN the block path."""
    s = locomotive.with_params(omega=1.05)
    cs = s.compile("reduced")
    n, P = 64, 30
    columns = np.repeat(cs.column[:, None], members, axis=1)
    start = np.repeat(initial_state(s, "reduced")[:, None], members, axis=1)
    kept = run_fixed(cs, columns, start.copy(), P, n, crossing_capacity=64 * P, series_stride=1)
    bare = run_fixed(cs, columns, start.copy(), P, n)
    h = 2 * math.pi / 1.05 / n
    gap_row = kernel(cs).O_MESH_GAP            # mesh j's backlash is row gap_row + j of the column
    assert np.all(bare.stats["rhs_evaluations"] == P * n * 4 + 1)
    assert np.array_equal(kept.impacts_drive, bare.impacts_drive)
    assert np.array_equal(kept.impacts_back, bare.impacts_back)
    assert np.array_equal(kept.state, bare.state)
    for m in range(members):
        c = kept.crossings[m]
        assert len(c["tau"]) > 100
        located = kept.stats["rhs_evaluations"][m] - (P * n * 4 + 1)
        assert 0 < located <= 3.5 * len(c["tau"])
        theta_errors = []
        for tau, j, side in zip(c["tau"], c["mesh"], c["side"]):
            i = min(int(tau // h), P * n - 1)
            level = side * cs.column[gap_row + j]
            x0, x1 = kept.series_x[i, j, m] - level, kept.series_x[i + 1, j, m] - level
            d0, d1 = h * kept.series_v[i, j, m], h * kept.series_v[i + 1, j, m]
            # the Hermite cubic in theta, highest power first
            cubic = [2 * x0 + d0 - 2 * x1 + d1, -3 * x0 - 2 * d0 + 3 * x1 - d1, d0, x0]
            theta = (tau - i * h) / h
            roots = [r.real for r in np.roots(cubic) if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= 1 + 1e-9]
            if theta >= 1.0 - 1e-12 and not roots:
                continue                      # landed on the surface at the step end
            theta_errors.append(min(abs(theta - r) for r in roots))
        assert max(theta_errors) < 1e-9


def test_refined_kv_peaks_converge_faster_than_sampled_maxima(locomotive):
    """On a smooth peak (zero clearances) the sampled maximum is off by O(h^2); the
    parabola through the three samples around it follows the integration."""
    s = locomotive.with_params(omega=1.05, b=0, b_1=0, b_2=0, b_3=0, b_4=0)
    cs = s.compile("reduced")
    column = cs.column[:, None]
    y = run_fixed(cs, column, initial_state(s, "reduced")[:, None], 40, 512).state
    P = 2
    reference = run_fixed(cs, column, y, P, 8192).kv_max[:, :, 0]
    raw_err, refined_err = [], []
    for n in (64, 128, 256, 512):
        run = run_fixed(cs, column, y, P, n, series_stride=1)
        kv = run.series_kv[:, :, 0]
        raw = np.array([kv[p * n:(p + 1) * n + 1].max(axis=0) for p in range(P)])
        assert np.all(run.kv_max[:, :, 0] >= raw)
        raw_err.append(np.abs(raw - reference).max())
        refined_err.append(np.abs(run.kv_max[:, :, 0] - reference).max())
    for raw, refined in zip(raw_err, refined_err):
        assert refined < raw / 10
    assert refined_err[0] / refined_err[-1] > 8.0**2.6
    assert raw_err[0] / raw_err[-1] < 8.0**2.6


def flow_fd(cs, y, periods, delta, **kw):
    """Central differences of the flow map: columns perturbed as one ensemble."""
    n = y.size
    states = np.concatenate([y[:, None] + delta * np.eye(n), y[:, None] - delta * np.eye(n)], axis=1)
    cols = np.repeat(cs.column[:, None], 2 * n, axis=1)
    end = run_adaptive(cs, cols, states, periods, **kw).state
    return (end[:, :n] - end[:, n:]) / (2 * delta)


@pytest.mark.parametrize("name,params", [
    ("single-pair", dict(omega=1.5, xi_n2=0.05, eps_n2=0.2, f_m1=0.05, f_m2=0.05, e_m2=0.1, b=1.0)),
    ("locomotive", dict(omega=0.75)),
])
def test_the_monodromy_matrix_equals_finite_differences_of_the_flow(name, params):
    """On an impacting motion: the variational equations, stepped with the clearance
    events located, give the derivative of the flow across the switches."""
    system = geardyn.load(name).with_params(**params)
    cs = system.compile("reduced")
    tight = dict(rtol=1e-12, atol=1e-13)
    y = run_fixed(cs, cs.column[:, None], initial_state(system, "reduced")[:, None], 60, 256).state[:, 0]
    run = run_adaptive(cs, cs.column[:, None], y[:, None], 1, monodromy=True, crossing_capacity=50, **tight)
    assert run.crossings[0]["tau"].size >= 2 and run.stats["events"][0] >= 2      # contact switches inside
    fd = flow_fd(cs, y, 1, 1e-6, **tight)
    scale = np.abs(fd).max()
    assert np.abs(run.monodromy[:, :, 0] - fd).max() < 1e-6 * scale
    # the same matrix in an ensemble and on threads
    both = run_adaptive(cs, np.repeat(cs.column[:, None], 2, 1), np.repeat(y[:, None], 2, 1), 1, monodromy=True,
                        parallel=True, **tight)
    assert np.array_equal(both.monodromy[:, :, 1], run.monodromy[:, :, 0])


def test_extremes_match_a_dense_sampling(locomotive):
    system = locomotive.with_params(omega=0.75)
    cs = system.compile("reduced")
    y = run_fixed(cs, cs.column[:, None], initial_state(system, "reduced")[:, None], 40, 256).state
    run = run_adaptive(cs, cs.column[:, None], y, 2, extremes=True, samples_per_period=4096, rtol=1e-11, atol=1e-12)
    x = run.series_x[:, :, 0]
    # a dense sampling misses the true extreme by at most its curvature times (dt/2)^2
    dt = 2 * math.pi / 0.75 / 4096
    assert np.all(run.mesh_x_min[:, 0] <= x.min(axis=0) + 1e-12)
    assert np.all(run.mesh_x_min[:, 0] >= x.min(axis=0) - 2 * dt ** 2)
    assert np.all(run.mesh_x_max[:, 0] >= x.max(axis=0) - 1e-12)
    assert np.all(run.mesh_x_max[:, 0] <= x.max(axis=0) + 2 * dt ** 2)
    at = np.argmin(x, axis=0)
    assert np.all(np.abs(run.mesh_x_min_tau[:, 0] - run.series_tau[at, 0]) < 2 * dt)
    assert run.bearing_x_min.shape == (len(cs.bearing_coord), 1)
    assert np.all(run.bearing_x_min <= run.bearing_x_max)


@pytest.mark.parametrize("form", ["full", "reduced"])
def test_the_idler_train_runs_through_every_path_and_matches_the_oracle(form):
    """A second gear train (3 gears, 2 meshes, a rigid bearing) against solve_ivp on the
    numpy model: fixed RK4, adaptive with events, an ensemble, and tangents."""
    system = geardyn.load(str(IDLER)).with_params(omega=0.9)
    cs = system.compile(form)
    y0 = initial_state(system, form)
    oracle = NumpyModel(cs)
    T = 2 * math.pi / 0.9
    ref = solve_ivp(oracle, (0, 2 * T), y0, method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]
    fixed = run_fixed(cs, cs.column[:, None], y0[:, None], 2, 4096).state[:, 0]
    adaptive = run_adaptive(cs, cs.column[:, None], y0[:, None], 2, rtol=1e-11, atol=1e-12).state[:, 0]
    scale = np.abs(ref).max()
    assert np.abs(fixed - ref).max() < 1e-6 * scale
    assert np.abs(adaptive - ref).max() < 1e-7 * scale
    cols = np.repeat(cs.column[:, None], 3, axis=1)
    ens = run_fixed(cs, cols, np.repeat(y0[:, None], 3, axis=1), 2, 4096, with_tangent=True, parallel=True)
    assert np.array_equal(ens.state[:, 2], fixed)
    mono = run_adaptive(cs, cs.column[:, None], y0[:, None], 1, monodromy=True, rtol=1e-12, atol=1e-13)
    fd = flow_fd(cs, y0, 1, 1e-6, rtol=1e-12, atol=1e-13)
    assert np.abs(mono.monodromy[:, :, 0] - fd).max() < 1e-6 * np.abs(fd).max()


def test_a_diverging_member_is_reported_and_the_others_are_not(locomotive):
    """RK4 far beyond its stability limit (4 steps per period against the stiffest mode)."""
    system = locomotive.with_params(omega=0.2)
    cs = system.compile("reduced")
    cols = np.repeat(cs.column[:, None], 2, axis=1)
    cols[0, 1] = 2.5                                  # member 1 resolves its modes with 8 steps
    y0 = np.repeat(initial_state(system, "reduced")[:, None], 2, axis=1)
    run = run_fixed(cs, cols, y0, 20, 8)
    assert run.status[0] == STATUS_DIVERGED and run.diverged[0]
    assert run.status_names[0] == "diverged"
    ok = run_fixed(cs, cs.column[:, None], y0[:, :1], 3, 512)
    assert ok.status[0] == STATUS_OK
    assert np.isfinite(ok.state).all()


def test_the_tangent_is_the_linearised_flow(locomotive):
    """With tangents on, the state is bit for bit the same and the tangent equals the
    monodromy matrix applied to the start vector (same steps, fixed RK4)."""
    system = locomotive.with_params(omega=1.05)
    cs = system.compile("reduced")
    y0 = initial_state(system, "reduced")[:, None]
    plain = run_fixed(cs, cs.column[:, None], y0, 2, 256)
    with_t = run_fixed(cs, cs.column[:, None], y0, 2, 256, with_tangent=True)
    assert np.array_equal(plain.state, with_t.state)
    growth = np.exp(with_t.log_growth[:, 0].sum())
    v0 = default_tangent(y0.shape[0], 1)[:, 0]
    fd = (run_fixed(cs, cs.column[:, None], y0 + 1e-7 * v0[:, None], 2, 256).state
          - run_fixed(cs, cs.column[:, None], y0 - 1e-7 * v0[:, None], 2, 256).state)[:, 0] / 2e-7
    np.testing.assert_allclose(growth * with_t.tangent[:, 0], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def _loop_clobbers(function) -> set[str]:
    """Names a generated step assigns inside its loop over tangent vectors that it has also
    assigned before that loop: a stage's contact or phase overwritten by the Jacobian's own
    locals for the next vector."""
    import ast

    loops = [node for node in ast.walk(function) if isinstance(node, ast.For) and node.target.id == "t"]
    inside = {target.id for loop in loops for node in ast.walk(loop) if isinstance(node, ast.Assign)
              for target in node.targets if isinstance(target, ast.Name)}
    in_loops = {id(node) for loop in loops for node in ast.walk(loop)}
    before = {target.id for node in ast.walk(function) if isinstance(node, ast.Assign) and id(node) not in in_loops
              for target in node.targets if isinstance(target, ast.Name)}
    return inside & before


def test_the_tangent_loop_overwrites_nothing_computed_before_it():
    """With two or more excitation harmonics the bodies name cos(h theta) of mesh j c<j>_<h>,
    which once was also the name of stage j's contact h: the tangent of every gear train with
    three or more contacts used a cosine as a contact (found 2026-12-17). Checked on the
    generated text, for every step of every tableau."""
    import ast

    from geardyn.kernels.specialise import module_source

    system = geardyn.load("locomotive").with_harmonics(stiffness=3, te=3)
    tree = ast.parse(module_source(equations(system.compile("reduced"))))
    steps = [node for node in tree.body if isinstance(node, ast.FunctionDef)
             and node.name.startswith(("rk_step_", "tangent_step_"))]
    assert {node.name for node in steps} >= {"rk_step_rk4", "rk_step_dopri5", "tangent_step_dopri5"}
    for function in steps:
        assert not _loop_clobbers(function), function.name


def test_the_tangent_with_excitation_harmonics_is_the_linearised_flow():
    """The idler train (2 meshes, 4 bearings) with two harmonics of stiffness and TE: the
    fixed-step tangent equals central differences of the flow (it was off by 37 % when a
    harmonic's cosine took a contact's name)."""
    system = geardyn.load(str(IDLER)).with_harmonics(stiffness=2, te=2).with_params(omega=0.9)
    cs = system.compile("reduced")
    y0 = initial_state(system, "reduced")[:, None]
    with_t = run_fixed(cs, cs.column[:, None], y0, 2, 256, with_tangent=True)
    growth = np.exp(with_t.log_growth[:, 0].sum())
    v0 = default_tangent(y0.shape[0], 1)[:, 0]
    fd = (run_fixed(cs, cs.column[:, None], y0 + 1e-7 * v0[:, None], 2, 256).state
          - run_fixed(cs, cs.column[:, None], y0 - 1e-7 * v0[:, None], 2, 256).state)[:, 0] / 2e-7
    assert np.abs(growth * with_t.tangent[:, 0] - fd).max() < 1e-6 * np.abs(fd).max()
