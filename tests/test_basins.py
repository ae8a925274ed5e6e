"""Coexisting attractors and their basins (issue 12).

Truth comes from outside the census: the up/down continuation sweep (a different
procedure: each point starts from the previous point's attractor), long simulations
from start states in each basin, the binomial law of the fractions, and a grid over
the same box as the random census. Sizes are tiny (64-256 start states).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

import geardyn
from geardyn.analysis import basins as B
from geardyn.analysis.simulate import simulate
from geardyn.errors import GeardynInputError
from geardyn.sweeps.executors import LocalExecutor

ISSUE = dict(xi_n2=0.05, eps_n2=0, f_m1=0.05, f_m2=0.05, e_m2=0.05, b=1)
SWEEP = np.round(np.linspace(0.6, 0.9, 13), 6)          # step 0.025


@pytest.fixture(scope="module")
def pair(single_pair):
    return single_pair.with_params(**ISSUE)


@pytest.fixture(scope="module")
def sweep(pair):
    return geardyn.bifurcation(pair, "omega", SWEEP, "both")


@pytest.fixture(scope="module")
def inside(pair):
    return B.attractors(pair, 0.75, samples=128, seed=7)


def _sweep_point(sweep, direction, omega):
    d = sweep.sel(direction=direction, omega=omega)
    return str(d["motion"].values[0]), float(d["poincare_x"].values[0, 0])


def test_hysteresis_interval_has_exactly_the_two_sweep_attractors(sweep, inside):
    start, end = float(sweep["coexistence_start"].values[0]), float(sweep["coexistence_end"].values[0])
    assert start <= 0.75 <= end
    assert sorted(inside["motion"].values[:, 0]) == ["1-0-0", "1-1-0"]
    assert inside["fraction"].sum() == pytest.approx(1.0, abs=1e-12)
    assert int(inside["failed_count"]) == 0 and (inside["count"] > 0).all()
    # the same two attractors as the sweeps: label and sigma_n point
    for direction in ("up", "down"):
        label, x = _sweep_point(sweep, direction, 0.75)
        a = int(np.flatnonzero(inside["motion"].values[:, 0] == label)[0])
        assert inside["poincare_x"].values[a, 0, 0] == pytest.approx(x, abs=1e-6)


@pytest.mark.parametrize("omega", [0.6, 0.9])
def test_outside_the_interval_one_attractor_takes_every_start(pair, sweep, omega):
    ds = B.attractors(pair, omega, samples=64, seed=7)
    assert ds.sizes["attractor"] == 1
    assert float(ds["fraction"][0]) == 1.0
    label, x = _sweep_point(sweep, "up", omega)
    assert _sweep_point(sweep, "down", omega)[0] == label
    assert ds["motion"].values[0, 0] == label
    assert ds["poincare_x"].values[0, 0, 0] == pytest.approx(x, abs=1e-6)
    assert (ds["basin"].values == 0).all()


def test_every_attractor_is_reached_by_a_long_simulation_from_its_basin(pair, inside):
    n_steps = inside.attrs["steps_per_period"]
    for a in range(inside.sizes["attractor"]):
        members = np.flatnonzero(inside["basin"].values == a)
        for m in (members[0], members[-1]):          # the representative and another start in the basin
            run = simulate(pair, 0.75, state=inside["start_state"].values[m], transient=1500, periods=4,
                           steps_per_period=n_steps, samples_per_period=4)
            assert str(run["motion"].values[0]) == inside["motion"].values[a, 0]
            np.testing.assert_allclose(run["poincare_x"].values[0, -1], inside["poincare_x"].values[a, 0, 0],
                                       atol=1e-7)
            np.testing.assert_allclose(run["poincare_v"].values[0, -1], inside["poincare_v"].values[a, 0, 0],
                                       atol=1e-7)


def test_representative_orbit_closes_after_its_period(inside):
    for a in range(inside.sizes["attractor"]):
        x = inside["orbit_x"].values[a, 0]
        x = x[np.isfinite(x)]
        assert x[0] == pytest.approx(inside["poincare_x"].values[a, 0, 0], abs=1e-12)
        assert x[-1] == pytest.approx(x[0], abs=1e-6)              # period 1: back on the sigma_n point
    # 1-1-0 leaves the contact region x > b once per period; 1-0-0 stays in contact
    impacting = int(np.flatnonzero(inside["motion"].values[:, 0] == "1-1-0")[0])
    quiet = 1 - impacting
    assert np.nanmin(inside["orbit_x"].values[impacting, 0]) < 1.0 < np.nanmax(inside["orbit_x"].values[impacting, 0])
    assert np.nanmin(inside["orbit_x"].values[quiet, 0]) > 1.0                 # never leaves contact


def test_confidence_interval_shrinks_like_one_over_sqrt_n(pair):
    big = B.attractors(pair, 0.75, samples=256, seed=11)
    small = B.attractors(pair, 0.75, samples=64, seed=11)
    # nested draws: the 64 are the first 64 of the 256
    np.testing.assert_array_equal(small["start_state"].values, big["start_state"].values[:64])
    for ds in (small, big):
        N = ds.sizes["start"]
        p = ds["fraction"].values
        half = 0.5 * (ds["fraction_high"].values - ds["fraction_low"].values)
        np.testing.assert_allclose(half * np.sqrt(N), 1.959964 * np.sqrt(p * (1 - p)), rtol=0.12)
    label = "1-1-0"
    ps = float(small["fraction"].values[small["motion"].values[:, 0] == label][0])
    pb = float(big["fraction"].values[big["motion"].values[:, 0] == label][0])
    half_small = 1.959964 * np.sqrt(pb * (1 - pb) / 64)
    assert abs(ps - pb) <= half_small


def test_wilson_interval_exact_values():
    low, high = B.wilson_interval(np.array([0, 5, 10]), 10)
    z = 1.959963984540054
    assert low[0] == 0.0 and high[0] == pytest.approx(z * z / (10 + z * z))
    assert low[2] == pytest.approx(10 / (10 + z * z)) and high[2] == 1.0
    assert 0.5 - low[1] == pytest.approx(high[1] - 0.5)


def test_grid_fraction_agrees_with_random_census_over_the_same_box(pair):
    box = {"x12": (0.0, 2.0), "v12": (-1.0, 1.0)}
    img = B.basins(pair, 0.75, x=("x12", 0.0, 2.0, 16), y=("v12", -1.0, 1.0, 16))
    census = B.attractors(pair, 0.75, samples=192, seed=5, region=box)
    assert img["basin_image"].shape == (16, 16)
    assert set(img["motion"].values[:, 0]) == set(census["motion"].values[:, 0]) == {"1-0-0", "1-1-0"}
    for a in range(img.sizes["attractor"]):
        label = img["motion"].values[a, 0]
        pg = float(img["fraction"][a])
        c = int(np.flatnonzero(census["motion"].values[:, 0] == label)[0])
        assert float(census["fraction_low"][c]) - 0.05 <= pg <= float(census["fraction_high"][c]) + 0.05
    # grid points in row-major (y, x) order
    k = 3 * 16 + 5
    assert img["start_state"].values[k, 0] == pytest.approx(img["grid_x"].values[5])
    assert img["start_state"].values[k, 1] == pytest.approx(img["grid_y"].values[3])
    assert img["basin_image"].values[3, 5] == img["basin"].values[k]


def test_same_seed_same_numbers_on_any_executor(pair):
    reference = B.attractors(pair, 0.8, samples=130, seed=3, executor=LocalExecutor(1))
    threads = B.attractors(pair, 0.8, samples=130, seed=3, executor=LocalExecutor(2))
    xr.testing.assert_identical(reference, threads)
    distributed = pytest.importorskip("distributed")
    from geardyn.sweeps.executors import DaskExecutor

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = distributed.Client(cluster)
    try:
        dask = B.attractors(pair, 0.8, samples=130, seed=3, executor=DaskExecutor(client=client))
    finally:
        client.close()
        cluster.close()
    xr.testing.assert_identical(reference, dask)
    other = B.attractors(pair, 0.8, samples=130, seed=4, executor=LocalExecutor(1))
    assert not np.array_equal(other["start_state"].values, reference["start_state"].values)


def test_fractions_along_omega_follow_the_branches(pair):
    ds = B.basin_fractions(pair, "omega", [0.6, 0.7, 0.75, 0.8, 0.9], samples=64, seed=2)
    np.testing.assert_allclose(ds["fraction"].sum("branch") + ds["failed_fraction"], 1.0, atol=1e-12)
    assert ds.sizes["branch"] == 2
    quiet = int(np.flatnonzero(ds["motion"].sel(omega=0.6).values[:, 0] == "1-0-0")[0])
    loud = 1 - quiet
    assert list(ds["present"].values[:, quiet]) == [True, True, True, True, False]
    assert list(ds["present"].values[:, loud]) == [False, False, True, True, True]
    assert set(ds["motion"].values[ds["present"].values[:, quiet], quiet, 0]) == {"1-0-0"}
    assert set(ds["motion"].values[ds["present"].values[:, loud], loud, 0]) == {"1-1-0"}
    # the census at one value is the census of attractors() with the same seed and box
    single = B.attractors(pair, 0.75, samples=64, seed=2)
    for a in range(single.sizes["attractor"]):
        g = quiet if single["motion"].values[a, 0] == "1-0-0" else loud
        assert float(ds["fraction"].sel(omega=0.75)[g]) == float(single["fraction"][a])
    assert float(ds["coexistence_start"][0]) == 0.75 and float(ds["coexistence_end"][0]) == 0.8


def test_locomotive_coexistence_point_holds_both_sweep_attractors(locomotive):
    values = np.round(np.linspace(0.56, 0.59, 16), 6)             # step 0.002
    sweep = geardyn.bifurcation(locomotive, "omega", values, "both")
    omega = 0.576
    starts, ends = sweep["coexistence_start"].values, sweep["coexistence_end"].values
    assert any(s <= omega <= e for s, e in zip(starts, ends))
    census = B.attractors(locomotive, omega, samples=64, seed=0)
    for direction in ("up", "down"):
        d = sweep.sel(direction=direction, omega=omega)
        n = int(np.lcm.reduce(d["period"].values))
        target = B.member_points(d["poincare_x"].values, d["poincare_v"].values, n)
        hits = []
        for a in range(census.sizes["attractor"]):
            if list(census["motion"].values[a]) != [str(m) for m in d["motion"].values]:
                continue
            pts = B.member_points(census["poincare_x"].values[a], census["poincare_v"].values[a], n)
            hits.append(B.hausdorff(pts, target) / B.set_size(pts, target))
        assert hits and min(hits) < 1e-4, direction
    assert census["fraction"].sum() + census["failed_fraction"] == pytest.approx(1.0)
    # every census attractor is where a long simulation from a start in its basin ends
    n_steps = census.attrs["steps_per_period"]
    for a in range(census.sizes["attractor"]):
        m = int(np.flatnonzero(census["basin"].values == a)[-1])        # not the representative
        assert m != int(census["representative"][a])
        run = simulate(locomotive, omega, state=census["start_state"].values[m], transient=1500, periods=8,
                       steps_per_period=n_steps, samples_per_period=4)
        assert [str(v) for v in run["motion"].values] == list(census["motion"].values[a])
        n = int(np.lcm.reduce(census["period"].values[a]))
        end = B.member_points(run["poincare_x"].values, run["poincare_v"].values, n)
        pts = B.member_points(census["poincare_x"].values[a], census["poincare_v"].values[a], n)
        assert B.hausdorff(end, pts) < 1e-6 * B.set_size(end, pts)


def test_store_resumes_to_the_same_census(pair, tmp_path):
    path = tmp_path / "census.zarr"
    reference = B.attractors(pair, 0.75, samples=200, seed=9)
    calls = {"n": 0}

    def stop_after_two(n):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        B.attractors(pair, 0.75, samples=200, seed=9, store=path, executor=LocalExecutor(1), progress=stop_after_two)
    import zarr

    done = np.asarray(zarr.open_group(str(path), mode="r")["row_done"][...])
    assert 1 <= done.sum() < done.size
    seen = []
    resumed = B.attractors(pair, 0.75, samples=200, seed=9, store=path, resume=True, progress=seen.append)
    assert sum(seen) == 200 - 64 * int(done.sum())              # only the missing tasks ran
    for name in ("basin", "fraction", "poincare_x", "start_state", "motion"):
        np.testing.assert_array_equal(resumed[name].values, reference[name].values)
    stored = B.open_census(path)
    np.testing.assert_array_equal(stored["basin"].values, reference["basin"].values)
    # a damaged store is repaired on resume: the lost task is recomputed, to the same census
    chunks = [c for c in (path / "status").iterdir() if not c.name.startswith(".")]
    chunks[0].unlink()
    seen = []
    repaired = B.attractors(pair, 0.75, samples=200, seed=9, store=path, resume=True, progress=seen.append)
    assert 0 < sum(seen) < 200
    np.testing.assert_array_equal(repaired["basin"].values, reference["basin"].values)
    with pytest.raises(GeardynInputError, match="exists"):
        B.attractors(pair, 0.75, samples=200, seed=9, store=path)
    with pytest.raises(GeardynInputError, match="other settings"):
        B.attractors(pair, 0.75, samples=200, seed=10, store=path, resume=True)
    # without confirmation every member computes its exponent: its stored rows would differ
    with pytest.raises(GeardynInputError, match="other settings"):
        B.attractors(pair, 0.75, samples=200, seed=9, store=path, resume=True, confirm=0)


def test_grouping_merges_phases_and_separates_distinct_sets():
    # a period-2 orbit recorded from either phase is one attractor; a shifted one is not
    a = np.array([[1.0, 2.0, 1.0, 2.0]])
    rec = {"status": np.array(["ok"] * 3, dtype=object), "failed": np.zeros(3, bool), "irregular": np.zeros(3, bool),
           "motion": np.array([["2-1-0"]] * 3, dtype=object),
           "period": np.array([[2], [2], [2]]),
           "poincare_x": np.array([a, a[:, ::-1], a + 0.5]), "poincare_v": np.zeros((3, 1, 4))}
    label, found = B.group_members(rec)
    assert list(label) == [0, 0, 1] and [len(f.members) for f in found] == [2, 1]


def test_bad_input_is_one_line(pair):
    with pytest.raises(GeardynInputError, match="samples"):
        B.attractors(pair, 0.75, samples=0)
    with pytest.raises(GeardynInputError, match="state coordinate"):
        B.attractors(pair, 0.75, samples=8, region={"x99": (0, 1)})
    with pytest.raises(GeardynInputError, match="low must be"):
        B.attractors(pair, 0.75, samples=8, region={"x12": (1, 0)})
    with pytest.raises(GeardynInputError, match="seed"):
        B.attractors(pair, 0.75, samples=8, seed=-1)
    with pytest.raises(GeardynInputError, match="another coordinate"):
        B.basins(pair, 0.75, x=("x12", 0, 1, 4), y=("x12", 0, 1, 4))
    with pytest.raises(GeardynInputError, match="omega"):
        B.attractors(pair, -1.0, samples=8)


def test_plots_write_files(pair, inside, tmp_path):
    from geardyn.plots import basins as P

    from matplotlib.colors import to_hex

    img = B.basins(pair, 0.75, x=("x12", -1, 3, 12), y=("v12", -2, 2, 10), confirm=0)
    fig = P.basin_image(img, tmp_path / "img.png")
    # every grid cell has the colour of the attractor its start state reached
    mesh = fig.axes[0].collections[0]
    drawn = np.array([to_hex(c) for c in mesh.cmap(mesh.norm(np.asarray(mesh.get_array()).ravel()))])
    colors = P.attractor_colors(img)
    np.testing.assert_array_equal(drawn, np.array(colors)[img["basin_image"].values.ravel()])
    assert set(drawn) == set(colors) and len(set(colors)) == img.sizes["attractor"] == 2
    P.census_plot(inside, tmp_path / "census.svg")
    frac = B.basin_fractions(pair, "omega", [0.7, 0.75, 0.8, 0.85], samples=32, sweep=True)
    events = geardyn.continuation(pair, "omega", 0.7, 0.9, step=0.02)       # a real branch: its SN and grazing
    kinds, values = events["event_kind"].values.tolist(), events["event_value"].values.tolist()
    assert "SN" in kinds and "grazing" in kinds
    assert P.branch_events(events) == (sorted(v for k, v in zip(kinds, values) if k == "SN"),
                                       sorted(v for k, v in zip(kinds, values) if k == "grazing"))
    fig = P.basin_fraction_plot(frac, tmp_path / "frac.pdf", folds=[0.8], branches=[events])
    ax = fig.axes[0]
    # the located folds (SN, dashed) and grazings (dotted) inside the range, and the given fold
    marked = {ls: sorted(float(line.get_xdata()[0]) for line in ax.lines if line.get_linestyle() == ls)
              for ls in ("--", ":")}
    in_range = [(k, v) for k, v in zip(kinds, values) if 0.7 <= v <= 0.85]
    assert marked["--"] == pytest.approx(sorted([v for k, v in in_range if k == "SN"] + [0.8]))
    assert marked[":"] == pytest.approx(sorted(v for k, v in in_range if k == "grazing"))
    assert len(marked["--"]) >= 2 and len(marked[":"]) >= 1
    # the up/down sweeps' coexistence interval, hatched
    spans = []
    for patch in ax.patches:
        if patch.get_hatch() == "////":
            xs = [patch.get_x(), patch.get_x() + patch.get_width()] if hasattr(patch, "get_x") \
                else list(patch.get_xy()[:, 0])
            spans.append((min(xs), max(xs)))
    assert spans == [(float(frac["coexistence_start"][0]), float(frac["coexistence_end"][0]))] == [(0.75, 0.8)]
    for name in ("img.png", "census.svg", "frac.pdf"):
        assert (tmp_path / name).stat().st_size > 1000
    colors = P.attractor_colors(inside)
    assert len(set(colors)) == inside.sizes["attractor"]
    by_motion = dict(zip(inside["motion"].values[:, 0], colors))
    assert by_motion["1-0-0"] == "#d62728" and by_motion["1-1-0"] == "#000000"
    # the paper's families: I = 0 red, 1 black, 2 blue, irregular grey; further shades differ
    assert [P.family_shade(i, 0) for i in (0, 1, 2, None)] == ["#d62728", "#000000", "#1f4fd6", "#c4c4c4"]
    assert len({P.family_shade(2, k) for k in range(6)}) == 6


def test_cli_census_image_and_fractions(tmp_path):
    from geardyn.cli import main

    sets = sum((["--set", f"{k}={v}"] for k, v in ISSUE.items()), [])
    base = ["basins", "--system", "single-pair", *sets, "-q"]
    for extra in (["--omega", "0.75", "--samples", "64", "-o", str(tmp_path / "c.nc"), "--plot", str(tmp_path / "c.png")],
                  ["--omega", "0.75", "--grid", "x12=0:2:6", "--grid", "v12=-1:1:5", "-o", str(tmp_path / "g.zarr")],
                  ["--param", "omega", "--start", "0.7", "--stop", "0.8", "--num", "3", "--samples", "16",
                   "--no-sweep", "--plot", str(tmp_path / "f.png")]):
        with pytest.raises(SystemExit) as exc:
            main(base + extra)
        assert exc.value.code == 0, extra
    census = xr.open_dataset(tmp_path / "c.nc")
    assert sorted(census["motion"].values[:, 0]) == ["1-0-0", "1-1-0"]
    stored = B.open_census(tmp_path / "g.zarr")
    assert stored["basin_image"].shape == (5, 6)
    assert (tmp_path / "c.png").exists() and (tmp_path / "f.png").exists()
    # the Zarr store: the same command again is refused, with --resume it finds every task done
    grid = ["--omega", "0.75", "--grid", "x12=0:2:6", "--grid", "v12=-1:1:5", "-o", str(tmp_path / "g.zarr")]
    with pytest.raises(SystemExit) as exc:
        main(base + grid)
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(base + grid + ["--resume"])
    assert exc.value.code == 0
    xr.testing.assert_identical(B.open_census(tmp_path / "g.zarr"), stored)


def test_cli_progress_bar_counts_start_states(capsys):
    from geardyn.cli import main

    sets = sum((["--set", f"{k}={v}"] for k, v in ISSUE.items()), [])
    with pytest.raises(SystemExit) as exc:
        main(["basins", "--system", "single-pair", *sets, "--omega", "0.75", "--samples", "70", "--confirm", "0"])
    assert exc.value.code == 0
    err = capsys.readouterr().err
    assert "basins" in err and "70/70" in err and "start states/s" in err     # the finished bar


@pytest.mark.parametrize("args, words", [
    (["--samples", "0"], ["samples", "positive"]),
    (["--grid", "x12=0:2:4"], ["--grid", "two axes"]),
    (["--grid", "x12=0:2", "--grid", "v12=0:1:3"], ["--grid", "NAME=LOW:HIGH:N"]),
    (["--region", "x12=a:b"], ["--region", "numbers"]),
    (["--param", "omega", "--start", "0.7"], ["give all four"]),
    (["-o", "out.txt"], ["--output", ".nc or .zarr"]),
    (["--resume", "-o", "x.nc"], ["--resume", ".zarr"]),
    (["--branches", "missing.nc"], ["--branches", "does not exist"]),
])
def test_cli_bad_input_one_line(args, words, capsys):
    from geardyn.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["basins", "--system", "single-pair", "-q", *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    for w in words:
        assert w in err


def test_chaotic_members_form_one_irregular_attractor(locomotive):
    # omega = 1.6: the locomotive is chaotic (docs/analysis.md, lambda = 0.0736 by two methods)
    ds = B.attractors(locomotive, 1.6, samples=32, seed=0, confirm=0)
    assert ds.sizes["attractor"] == 1 and bool(ds["irregular"][0])
    assert list(ds["motion"].values[0]) == ["chaos"] * 3 and float(ds["fraction"][0]) == 1.0
    assert 0.05 < float(ds["lyapunov"][0]) < 0.1
    from geardyn.plots.basins import attractor_colors

    assert attractor_colors(ds) == ["#c4c4c4"]                  # irregular: the paper's grey


def _stable_orbits_at(branch, omega: float) -> int:
    """Stable period-1 orbits of a continuation branch at one omega (crossings of the curve)."""
    w, stable = branch["omega"].values, branch["stable"].values
    return int(sum(1 for k in range(len(w) - 1)
                   if min(w[k], w[k + 1]) <= omega < max(w[k], w[k + 1]) and stable[k] and stable[k + 1]))


def test_attractor_count_equals_stable_orbits_of_the_continuation(pair):
    # independent truth: periodic-orbit continuation through the folds (Newton shooting,
    # Floquet multipliers), not settling from start states
    branch = geardyn.continuation(pair, "omega", 0.70, 0.84)
    folds = sorted(float(v) for k, v in zip(branch["event_kind"].values, branch["event_value"].values) if k == "SN")
    assert len(folds) == 2 and 0.70 < folds[0] < 0.75 and 0.8 < folds[1] < 0.84
    values = [0.70, 0.72, 0.80, 0.835]
    expected = [_stable_orbits_at(branch, w) for w in values]
    assert expected == [1, 2, 2, 1]
    ds = B.basin_fractions(pair, "omega", values, samples=64, seed=1, sweep=False)
    assert list(ds["present"].values.sum(axis=1)) == expected
    from geardyn.plots.basins import branch_events

    assert branch_events(branch)[0] == folds


def test_members_without_the_tangent_classify_as_with_it(locomotive):
    """lyapunov_of='irregular' (the census' members under confirmation) gives every member
    the classification, sigma_n points, loads and final state of lyapunov_of='all'; only
    the members periodic while settling lack an exponent, and the chaotic ones keep theirs."""
    from geardyn.analysis.attractor import omega_max, settle_points

    results = {}
    for omega in (0.576, 1.6):                   # coexisting periodic attractors; chaos
        system = locomotive.with_params(omega=omega)
        cs = system.compile("reduced")
        starts = np.repeat(B.reference_state(system, "reduced")[:, None], 3, axis=1)
        starts[cs.n_coord:] += np.linspace(-1.0, 1.0, 3) * omega       # three start velocities
        columns = np.repeat(cs.column[:, None], 3, axis=1)
        results[omega] = [settle_points(cs, columns, starts, omega_max(system), B.census_config(), lyapunov_of=w)
                          for w in ("all", "irregular")]
    for omega, (full, lazy) in results.items():
        for a, b in zip(full, lazy):
            assert a.motions == b.motions and a.status == b.status
            for name in ("poincare_x", "poincare_v", "kv_max", "kv_min", "final_state"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert a.transient_periods == b.transient_periods and a.record_periods == b.record_periods
            if all(m.is_periodic for m in a.motions):
                assert a.lyapunov < 0 and np.isnan(b.lyapunov)
            else:
                assert b.lyapunov == a.lyapunov > 0.05
    assert all(m.is_periodic for r in results[0.576][0] for m in r.motions)
    assert not any(m.is_periodic for r in results[1.6][0] for m in r.motions)
    with pytest.raises(GeardynInputError, match="lyapunov_of"):
        settle_points(cs, columns, starts, 1.0, B.census_config(), lyapunov_of="some")


def test_cli_engineering_axes_on_the_fractions_plot(tmp_path, monkeypatch, locomotive):
    """basins --param rpm ... --engineering-axes: the fractions figure (from the real run)
    gets the speed of --gear in rpm on top, matching the omega axis through the kinematics."""
    import geardyn.cli.basins as cli_basins
    from geardyn.cli import main
    from geardyn.plots import basins as P
    from geardyn.units import omega_from_rpm, rpm_from_omega

    figures = []
    real = cli_basins.save_engineering
    monkeypatch.setattr(cli_basins, "save_engineering", lambda fig, *a, **k: (figures.append(fig), real(fig, *a, **k)))
    args = ["basins", "--param", "rpm", "--start", "400", "--stop", "450", "--num", "2", "--samples", "8",
            "--no-sweep", "--confirm", "0", "--transient-max", "32", "--max-period", "4", "--gear", "4", "-q",
            "-o", str(tmp_path / "f.nc"),
            "--plot", str(tmp_path / "f.png"), "--engineering-axes"]
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 0
    assert (tmp_path / "f.png").stat().st_size > 5000
    (fig,) = figures
    main_ax = fig.axes[0]
    ds = xr.load_dataset(tmp_path / "f.nc")
    np.testing.assert_array_equal(ds["omega"].values, omega_from_rpm(locomotive, np.array([400.0, 450.0]), "4"))
    (top,) = [c for c in main_ax.child_axes if "rpm" in c.get_xlabel()]
    assert top.get_xlabel() == "gear 4 speed (rpm)"
    np.testing.assert_allclose(top.get_xlim(), [400.0, 450.0], rtol=1e-12)      # the plotted range, in rpm
    np.testing.assert_allclose(top.get_xlim(), rpm_from_omega(locomotive, np.array(main_ax.get_xlim()), "4"),
                               rtol=1e-12)
    ticks = [t for t in top.get_xticks() if 400 <= t <= 450]
    assert len(ticks) >= 2                                   # rpm tick values inside the speed range
    # without the flag the same figure has no engineering axis
    assert not [c for c in P.basin_fraction_plot(ds).axes[0].child_axes if "rpm" in c.get_xlabel()]
