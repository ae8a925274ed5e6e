"""Motion classification n-p-q / nT-I: constructed signals, then systems whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from geardyn.analysis.classify import (DEFAULT_LYAPUNOV_TOLERANCE, DEFAULT_PERIOD_TOLERANCE, classify_mesh,
                                       detect_period, impact_state, impacts_per_period)
from geardyn.analysis.simulate import simulate


def orbit(points, repeats):
    """sigma_n points of a periodic orbit: `points` (n, 2) visited in turn, plus the closing point."""
    pts = np.asarray(points, dtype=float)
    return np.vstack([np.tile(pts, (repeats, 1)), pts[:1]])


THREE = [(1.10, 0.02), (0.85, -0.30), (1.30, 0.15)]


# ---------------------------------------------------------------- constructed signals

def test_period_three():
    section = orbit(THREE, 10)                     # 31 sigma_n points, 30 forcing periods
    assert detect_period(section) == 3
    drive = np.tile([1, 0, 2], 10)                 # 3 drive-flank impacts per response period
    back = np.tile([0, 1, 0], 10)                  # 1 back-flank impact per response period
    m = classify_mesh(section, drive, back)
    assert (m.period, m.impacts_drive, m.impacts_back, m.impact_state) == (3, 3, 1, 2)
    assert m.npq == "3-3-1" and m.nti == "3T-2"


def test_period_two_with_one_impact_per_forcing_period_on_each_flank():
    """p and q count per RESPONSE period: one drive and one back impact in every
    forcing period of a period-2 orbit is 2 + 2 per response period."""
    section = orbit([(1.0, 0.5), (-0.9, -0.4)], 8)
    ones = np.ones(16, dtype=int)
    m = classify_mesh(section, ones, ones)
    assert m.npq == "2-2-2" and m.nti == "2T-2"
    # one drive impact every other forcing period: 1 per response period, one flank
    m = classify_mesh(section, np.tile([1, 0], 8), np.zeros(16, dtype=int))
    assert m.npq == "2-1-0" and m.nti == "2T-1"


def test_period_one_without_impacts():
    section = orbit([(1.1, 0.0)], 12)
    m = classify_mesh(section, np.zeros(12, int), np.zeros(12, int))
    assert m.npq == "1-0-0" and m.nti == "1T-0" and m.impact_state == 0


def test_impact_counts_use_whole_response_periods_only():
    """A window that does not hold a whole number of response periods: p, q from the
    last whole periods (any 3 consecutive forcing periods of the pattern sum to 3 and 1)."""
    section = orbit(THREE, 10)
    drive = np.r_[7, np.tile([1, 0, 2], 10)]       # 31 counts; a leftover transient count first
    back = np.r_[5, np.tile([0, 1, 0], 10)]
    m = classify_mesh(section, drive, back)
    assert m.npq == "3-3-1"


def test_impacts_per_period_of_many_meshes_by_hand():
    """p of one count sequence for several periods at once, each worked out by hand:
    counts 0, 0, 2, 3 (5 in all) over 4 forcing periods."""
    counts = np.array([0, 0, 2, 3])
    periods = np.array([1, 2, 3, 4, 5, 0])
    drive = np.repeat(counts[:, None], periods.size, axis=1)
    p, q = impacts_per_period(drive, 2 * drive, periods)
    # n = 1: 5 / 4 repeats = 1.25 -> 1; n = 2: 5 / 2 = 2.5 -> 2 (half to even, as round());
    # n = 3: the last whole period, 0 + 2 + 3 -> 5; n = 4: 5; n = 5 > 4 periods and n = 0
    # (no period): the window's total, 5
    assert p.tolist() == [1, 2, 5, 5, 5, 5]
    assert q.tolist() == [2, 5, 10, 10, 10, 10]      # 2.5 -> 2, 5 -> 5 (10 / 2 periods), ...
    assert all(classify_mesh(None, counts, 2 * counts, period=int(n)).impacts_drive == want
               for n, want in zip(periods, p.tolist()))


def test_noise_below_the_tolerance_keeps_the_period():
    rng = np.random.default_rng(0)
    section = orbit(THREE, 10)
    noisy = section + rng.uniform(-0.4, 0.4, section.shape) * DEFAULT_PERIOD_TOLERANCE
    assert detect_period(noisy) == 3
    m = classify_mesh(noisy, np.tile([1, 0, 2], 10), np.tile([0, 1, 0], 10))
    assert m.npq == "3-3-1"


def test_noise_above_the_tolerance_is_not_periodic():
    rng = np.random.default_rng(1)
    section = orbit(THREE, 10) + rng.uniform(-1, 1, (31, 2)) * 20 * DEFAULT_PERIOD_TOLERANCE
    assert detect_period(section) == 0
    drive, back = np.tile([1, 0, 2], 10), np.tile([0, 1, 0], 10)
    # irregular: chaos if the largest Lyapunov exponent is positive, else quasi-periodic
    chaos = classify_mesh(section, drive, back, lyapunov=0.08)
    assert chaos.npq == "chaos" and chaos.nti == "chaos" and chaos.period == 0
    assert (chaos.impacts_drive, chaos.impacts_back, chaos.impact_state) == (30, 10, 2)   # totals in the window
    assert classify_mesh(section, drive, back, lyapunov=0.0).npq == "QP"
    assert classify_mesh(section, drive, back, lyapunov=0.5 * DEFAULT_LYAPUNOV_TOLERANCE).npq == "QP"
    assert classify_mesh(section, drive, back, lyapunov=2 * DEFAULT_LYAPUNOV_TOLERANCE).npq == "chaos"
    # a negative exponent without a period: stable, but longer than the limit or unsettled
    assert classify_mesh(section, drive, back, lyapunov=-0.1).npq == "long-period"
    # no exponent computed (e.g. full form or dopri5): it cannot be called QP or chaos
    assert classify_mesh(section, drive, back, lyapunov=float("nan")).npq == "aperiodic"
    assert classify_mesh(section, drive, back).npq == "aperiodic"      # no exponent available


def test_quasi_periodic_circle_map():
    """Points on an invariant circle rotating by an irrational angle never repeat."""
    k = np.arange(200)
    angle = 2 * np.pi * k * (np.sqrt(5) - 1) / 2
    section = np.stack([1 + 0.2 * np.cos(angle), 0.2 * np.sin(angle)], axis=1)
    assert detect_period(section, max_period=64) == 0
    assert classify_mesh(section, np.zeros(199, int), np.zeros(199, int), lyapunov=1e-4).npq == "QP"


def test_period_needs_two_repeats_in_the_window():
    """Five points of a period-3 orbit do not prove period 3; a period-6 orbit is not period 3."""
    assert detect_period(orbit(THREE, 1)[:5]) == 0
    assert detect_period(orbit(THREE, 2)) == 3
    six = [(1.0, 0.0), (0.9, 0.1), (0.8, 0.2), (1.0, 0.0 + 1e-2), (0.9, 0.1), (0.8, 0.2)]
    assert detect_period(orbit(six, 4)) == 6
    assert detect_period(orbit(six, 4), max_period=5) == 0
    assert detect_period(np.array([[np.nan, 0.0]] * 10)) == 0


def test_impact_state():
    assert [impact_state(0, 0), impact_state(3, 0), impact_state(0, 1), impact_state(2, 5)] == [0, 1, 1, 2]


# ---------------------------------------------------------------- systems with known answers

def crossings_per_period(x, level, samples_per_period, into="above"):
    """Entries into contact counted from the sampled series (independent of the kernel's counter)."""
    inside = x > level if into == "above" else x < level
    entries = np.flatnonzero(~inside[:-1] & inside[1:])
    return np.bincount(entries // samples_per_period, minlength=len(x) // samples_per_period)


def test_single_pair_far_below_resonance_is_1_0_0(single_pair):
    """omega = 0.3: quasi-static, the teeth never separate (x stays near f_m + b = 1.1)."""
    ds = simulate(single_pair, 0.3, transient=100, periods=16)
    assert ds["motion"].values.tolist() == ["1-0-0"]
    assert ds["motion_nti"].values.tolist() == ["1T-0"]
    x = ds["x"].sel(pair="12").values
    assert x.min() > 1.0 + 0.05 and abs(x.mean() - 1.1) < 0.01
    # the sigma_n points coincide: period 1
    px = ds["poincare_x"].sel(pair="12").values
    assert np.ptp(px) < 1e-6


def test_small_backlash_near_resonance_impacts_both_flanks(single_pair):
    """b = 0.05 << amplitude near omega = 1: the teeth hit the drive and the back flank each period."""
    ds = simulate(single_pair, 1.0, b=0.05, transient=200, periods=16)
    assert ds["motion"].values.tolist() == ["1-1-1"]
    assert ds["impact_state"].values.tolist() == [2]
    x = ds["x"].sel(pair="12").values[:-1]
    spp = 64
    assert x.max() > 0.05 + 0.3 and x.min() < -0.05 - 0.3
    drive = crossings_per_period(x, 0.05, spp, "above")
    back = crossings_per_period(x, -0.05, spp, "below")
    assert drive.tolist() == [1] * 16 and back.tolist() == [1] * 16
    flank = ds["crossing_flank"].sel(pair="12").values
    assert set(np.unique(flank[np.isfinite(flank)])) == {-1.0, 1.0}


def test_negative_static_load_classifies_relative_to_the_loaded_flank(locomotive):
    """Meshes 13 and 14 run on x < -b: their drive-flank impacts are entries into x < -b."""
    ds = simulate(locomotive, 0.5, transient=60, periods=8, samples_per_period=256)
    spp = 256
    assert ds["mesh_sign"].values.tolist() == [1.0, -1.0, -1.0]
    for pair, sign in (("12", 1.0), ("13", -1.0), ("14", -1.0)):
        d = ds.sel(pair=pair)
        x = d["x"].values[:-1]
        b = float(d["backlash"])
        drive = crossings_per_period(x, sign * b, spp, "above" if sign > 0 else "below")
        back = crossings_per_period(x, -sign * b, spp, "below" if sign > 0 else "above")
        assert drive.sum() > 0 and back.sum() == 0
        n = int(d["period"])
        assert n >= 1
        assert int(d["impacts_drive"]) == drive.sum() * n // len(drive)
        assert int(d["impacts_back"]) == 0 and int(d["impact_state"]) == 1
        assert str(d["motion"].values) == f"{n}-{int(d['impacts_drive'])}-0"


def test_settled_periods_of_an_ensemble_equal_settled_period_member_by_member():
    """The batched test gives every member the scalar test's answer: orbits of periods
    1..7 still converging (so the answer depends on where the trailing window starts),
    noise just above and below the tolerance, NaN in the window and in the last point."""
    from geardyn.analysis.classify import settled_period, settled_periods

    rng = np.random.default_rng(7)
    K, d, tol = 48, 4, 1e-5
    members, expected = [], []
    for m in range(60):
        n = int(rng.integers(1, 8))
        orbit = rng.normal(size=(n, d))
        decay = 10.0 ** -rng.uniform(0, 8) * np.exp(-rng.uniform(0.05, 1.0) * np.arange(K))[:, None]
        pts = orbit[np.arange(K) % n] + decay * rng.normal(size=(K, d))
        pts[-20:] += rng.choice([0.0, 0.3e-5, 3e-5]) * rng.normal(size=(20, d))
        if m % 11 == 3:
            pts[int(rng.integers(K - 16, K - 1))] = np.nan
        if m % 17 == 5:
            pts[-1, 0] = np.nan
        members.append(pts)
    P = np.stack(members, axis=1)
    for max_period in (128, 3):
        expected = [settled_period(P[:, m], max_period, tol) for m in range(P.shape[1])]
        got = settled_periods(P, max_period, tol)
        assert got.tolist() == expected
        assert len(set(expected)) >= 4          # the cases are not all alike
    for k in (8, 9, 12, 17):                    # short histories: few or no n can be tested
        assert settled_periods(P[-k:], 128, tol).tolist() == [settled_period(P[-k:, m], 128, tol)
                                                              for m in range(P.shape[1])]
    assert not settled_periods(P[-8:], 128, tol).any()


def test_is_irregular_of_one_motion_equals_the_array_rule():
    """The scalar path (one motion, no arrays) and the array path give the same answer for
    every kind, with periods around LONG_PERIOD, NaN and inf; enums, words and bytes."""
    from geardyn.schema import LONG_PERIOD, MotionKind, is_irregular

    kinds = list(MotionKind) + [k.value for k in MotionKind] + [MotionKind.PERIODIC.value.encode(), "", "1-0-0"]
    periods = [0, 1, LONG_PERIOD, LONG_PERIOD + 1, 128, float("nan"), float("inf")]
    cases = [(k, n) for k in kinds for n in periods]
    array = is_irregular([k.value if isinstance(k, MotionKind) else k for k, _ in cases], [n for _, n in cases])
    scalar = [is_irregular(k, n) for k, n in cases]
    assert all(isinstance(s, bool) for s in scalar)
    assert scalar == array.tolist()
    assert sum(scalar) > 10 and not all(scalar)


def test_detect_periods_of_many_sequences_equal_detect_period_one_by_one():
    from geardyn.analysis.classify import detect_periods

    rng = np.random.default_rng(3)
    seqs = []
    for m in range(40):
        n = int(rng.integers(1, 10))
        pts = rng.normal(size=(n, 2))[np.arange(17) % n]
        pts += rng.choice([0.0, 0.3e-4, 3e-4]) * rng.normal(size=pts.shape)
        if m % 9 == 4:
            pts[int(rng.integers(0, 17)), 1] = np.nan
        seqs.append(pts)
    P = np.stack(seqs, axis=1)
    for max_period in (128, 4):
        expected = [detect_period(P[:, m], max_period) for m in range(P.shape[1])]
        assert detect_periods(P, max_period).tolist() == expected
        assert len(set(expected)) >= 4


@pytest.mark.parametrize("grouping", ["alone", "ensemble"])
def test_settling_in_the_kernel_equals_the_chunk_by_chunk_loop(grouping, monkeypatch):
    """Fixed-step transients settle inside the kernel (each member stops at the first chunk's
    end where its sigma_n points repeat). Every field of every point equals what the
    chunk-by-chunk loop in Python gives (settled_periods on the same points), on the
    locomotive from periodic to chaotic motions, alone (scalar path) and as one ensemble
    (block path), with a chunk that does not divide the maximum, and with members that
    diverge (omega = 0.05 at 64 steps a period)."""
    import geardyn
    import geardyn.analysis.attractor as attractor
    from geardyn.analysis.simulate import initial_state
    from geardyn.options import SolverOptions

    system = geardyn.load("locomotive")
    cs = system.compile("reduced")
    omegas = np.array([0.05, 0.3, 0.62, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4, 2.8, 0.05])
    columns = np.repeat(cs.column[:, None], omegas.size, axis=1)
    columns[cs.layout.omega] = omegas
    states = np.repeat(initial_state(system, "reduced")[:, None], omegas.size, axis=1)
    options = SolverOptions(steps_per_period=64, chunk=12, transient_min=20, transient_max=100, max_period=16,
                            record_min=8, samples=16)
    groups = [[m] for m in range(omegas.size)] if grouping == "alone" else [list(range(omegas.size))]

    def points(in_kernel):
        monkeypatch.setattr(attractor, "SETTLE_IN_KERNEL", in_kernel)
        return [res for g in groups for res in attractor.settle_points(cs, columns[:, g], states[:, g], 1.0, options)]

    kernel, loop = points(True), points(False)
    transients = [r.transient_periods for r in kernel]
    assert kernel[0].status != "ok" and kernel[-1].status != "ok" and kernel[1].status == "ok"
    assert min(transients[1:-1]) < 100 and max(transients) == 108     # some settled, some ran every chunk
    assert_points_equal(kernel, loop)


def test_a_point_batch_holds_each_points_own_values():
    """settle_batch: every variable of `fields()` for member m is what member m's own
    PointResult gives (its properties, labels rendered from its Motions), for periodic,
    chaotic and diverged members, with several step counts in one ensemble; and the
    batch's points are settle_points' points."""
    import geardyn
    import geardyn.analysis.attractor as attractor
    from geardyn.analysis.simulate import initial_state
    from geardyn.options import SolverOptions

    system = geardyn.load("locomotive")
    cs = system.compile("reduced")
    omegas = np.array([0.05, 0.3, 1.2, 2.1, 2.8, 1.0])
    columns = np.repeat(cs.column[:, None], omegas.size, axis=1)
    columns[cs.layout.omega] = omegas
    states = np.repeat(initial_state(system, "reduced")[:, None], omegas.size, axis=1)
    states[0, -1] = np.nan                      # the last member diverges at once
    options = SolverOptions(min_steps=64, chunk=8, transient_min=8, transient_max=32, max_period=8,
                            record_min=8, samples=16)
    fastest = attractor.omega_max(system)
    batch = attractor.settle_batch(cs, columns, states, fastest, options)
    points = attractor.settle_points(cs, columns, states, fastest, options)
    assert_points_equal(batch.points(), points)
    assert len(set(batch.steps_per_period.tolist())) > 1 and "diverged" in batch.status and "ok" in batch.status
    fields = batch.fields()
    for m, point in enumerate(points):
        for name in ("period", "impacts_drive", "impacts_back", "impact_state", "motion", "motion_nti",
                     "motion_kind", "kv_max", "kv_min", "poincare_x", "poincare_v", "final_state"):
            mine, its = np.asarray(fields[name][m]), np.asarray(getattr(point, name))
            assert mine.shape == its.shape and np.array_equal(mine, its, equal_nan=mine.dtype.kind == "f"), name
        for name in ("status", "lyapunov", "transient_periods", "record_periods", "steps_per_period"):
            mine, its = fields[name][m], getattr(point, name)
            assert mine == its or (name == "lyapunov" and np.isnan(mine) and np.isnan(its)), (name, mine, its)
    assert batch.failed.tolist() == [p.failed for p in points]


def assert_points_equal(first, second):
    """Every field of every PointResult the same (NaN equal to NaN)."""
    assert len(first) == len(second)
    for a, b in zip(first, second):
        for name in a.__dataclass_fields__:
            x, y = getattr(a, name), getattr(b, name)
            if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                assert np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True), name
            else:
                assert x == y or (x != x and y != y), (name, x, y)


@pytest.mark.parametrize("lyapunov_of", ["all", "irregular"])
def test_windows_in_the_spare_lanes_of_longer_ones_equal_a_call_per_length(lyapunov_of, monkeypatch):
    """The recorded windows of an ensemble (4 to 16 periods for periodic points, 2
    max_period otherwise): members of shorter windows ride in the spare lanes of a longer
    window's block, on a period count per member. Every field of every point equals one
    call per window length, on the locomotive from periodic to chaotic motions as one
    ensemble (the block path), with the tangent for every member or only where a window
    without it finds no period."""
    import geardyn
    import geardyn.analysis.attractor as attractor
    from geardyn.analysis.simulate import initial_state
    from geardyn.options import SolverOptions

    system = geardyn.load("locomotive")
    cs = system.compile("reduced")
    omegas = np.array([0.3, 0.62, 0.9, 1.2, 1.5, 1.8, 2.1, 2.4, 2.8, 0.45, 1.05, 1.65, 0.05])
    columns = np.repeat(cs.column[:, None], omegas.size, axis=1)
    columns[cs.layout.omega] = omegas
    states = np.repeat(initial_state(system, "reduced")[:, None], omegas.size, axis=1)
    options = SolverOptions(steps_per_period=64, transient_min=16, transient_max=96, max_period=12, record_min=4,
                            samples=8)

    def points(in_spare_lanes):
        monkeypatch.setattr(attractor, "RECORD_IN_SPARE_LANES", in_spare_lanes)
        return attractor.settle_points(cs, columns, states, 1.0, options, lyapunov_of=lyapunov_of)

    merged, per_length = points(True), points(False)
    assert len({r.record_periods for r in merged if r.status == "ok"}) >= 3      # windows of several lengths
    assert merged[-1].status != "ok"                                              # one member diverges
    assert_points_equal(merged, per_length)
