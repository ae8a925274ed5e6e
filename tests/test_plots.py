"""Figures of geardyn.plots, drawn from real producer outputs: a single run of simulate,
locomotive sweeps of bifurcation and parameter_map at small sizes (every figure also
renders from the single pair's outputs in test_plots_producers.py). The assertions read
the expected regions, colours and labels from the same datasets."""

from __future__ import annotations


import numpy as np
import pytest
import xarray as xr
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

import geardyn
from geardyn import schema
from geardyn.errors import GeardynInputError
from geardyn.plots import (
    IMPACT_COLORS,
    IRREGULAR_COLOR,
    bifurcation_diagram,
    bifurcation_stack,
    hysteresis_diagram,
    kv_max_diagram,
    kv_max_map,
    kv_max_surface,
    motion_map,
    phase_diagram,
    phase_grid,
    time_response,
)
from geardyn.plots._common import parse_motion

PAIRS = ["12", "13", "14"]
#: short settling: enough for the regimes these tests look at, cheap on 2 cores
OPTS = geardyn.SolverOptions(transient_max=64, max_period=8, record_min=8, samples=8)


# ----------------------------------------------------------------- producer data

@pytest.fixture(scope="module")
def bd(locomotive) -> xr.Dataset:
    """Locomotive, b = 0.35, omega 0.3 .. 1.6 up and down: 1-0-0 (I = 0), 1-1-0 (I = 1),
    1-1-1 and 2-2-2 (I = 2), long-period and QP points, and an up/down coexistence of mesh 14."""
    ds = geardyn.bifurcation(locomotive, "omega", np.linspace(0.3, 1.6, 30), "both", options=OPTS, b=0.35)
    sub = ds.sel(direction="up", pair="12")
    periodic = sub["period"].values > 0
    assert {0, 1, 2} <= set(sub["impact_state"].values[periodic].tolist())
    assert schema.irregular(sub).any() and ds.sizes["interval"] > 0
    return ds


@pytest.fixture(scope="module")
def ds(locomotive) -> xr.Dataset:
    """A real simulate output: the paper's Fig. 8 point (mesh 12 in 1-1-1)."""
    run = geardyn.simulate(locomotive, 1.05, b=0.35, periods=8)
    assert run["motion"].values.tolist()[0] == "1-1-1"
    return run


@pytest.fixture(scope="module")
def pm(locomotive) -> xr.Dataset:
    """Locomotive map omega 0.1 .. 3.1 x b 0.05 .. 1.0 (24 x 6): 1T-0, 1T-1, 1T-2, 2T-1, 2T-2,
    4T-1, ... and irregular cells on mesh 12."""
    out = geardyn.parameter_map(locomotive, options=OPTS, omega=np.linspace(0.1, 3.1, 24),
                                b=np.linspace(0.05, 1.0, 6))
    labels = set(out["motion_nti"].sel(pair="12").values.ravel().tolist())
    assert {"1T-0", "1T-1", "1T-2"} <= labels and schema.irregular(out.sel(pair="12")).any()
    return out


# ----------------------------------------------------------------------- helpers

def _write_all(make, tmp_path, stem):
    """Call ``make(path)`` for each format; check the files and the returned figure."""
    for suffix in ("png", "svg", "pdf"):
        target = tmp_path / f"{stem}.{suffix}"
        fig = make(target)
        assert isinstance(fig, Figure)
        assert target.exists(), target
        assert target.stat().st_size > 2000, (target, target.stat().st_size)
    head = (tmp_path / f"{stem}.png").read_bytes()[:8]
    assert head == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / f"{stem}.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (tmp_path / f"{stem}.svg").read_bytes()[:2000]
    return fig


def _texts(fig):
    out = []
    for ax in fig.axes:
        out += [t.get_text() for t in ax.texts if t.get_visible()]
        out += [ax.get_title(loc) for loc in ("left", "center", "right")]
        out += [ax.get_xlabel(), ax.get_ylabel()]
    return out


# ------------------------------------------------------------------------- files

@pytest.mark.parametrize("name, call", [
    ("bifurcation", lambda d, p: bifurcation_diagram(d["bd"], path=p)),
    ("bifurcation_down", lambda d, p: bifurcation_diagram(d["bd"], pair="12", direction="down",
                                                          path=p)),
    ("kv_max", lambda d, p: kv_max_diagram(d["bd"], path=p)),
    ("hysteresis", lambda d, p: hysteresis_diagram(d["bd"], pair="12", path=p)),
    ("phase", lambda d, p: phase_diagram(d["ds"], pair="12", path=p)),
    ("phase_grid", lambda d, p: phase_grid([d["ds"]] * 4, pair="12", ncols=3, path=p)),
    ("time_response", lambda d, p: time_response(d["ds"], pair="12", path=p)),
    ("motion_map", lambda d, p: motion_map(d["pm"], pair="12", path=p)),
    ("kv_max_map", lambda d, p: kv_max_map(d["pm"], pair="12", path=p)),
    ("kv_max_surface", lambda d, p: kv_max_surface(d["pm"], pair="12", path=p)),
    ("bifurcation_stack", lambda d, p: bifurcation_stack(d["pm"], pair="12", path=p)),
])
def test_every_figure_writes_png_svg_pdf(name, call, bd, ds, pm, tmp_path):
    _write_all(lambda p: call({"bd": bd, "ds": ds, "pm": pm}, p), tmp_path, name)


def test_path_is_optional_and_nothing_is_written(bd, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fig = kv_max_diagram(bd)
    assert isinstance(fig, Figure)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("bad", ["figure.jpg", "figure", "figure.PNGX", "out/fig.eps"])
def test_unsupported_suffix_raises_before_plotting(bd, ds, pm, tmp_path, bad):
    for call in (lambda p: bifurcation_diagram(bd, path=p), lambda p: phase_diagram(ds, path=p),
                 lambda p: motion_map(pm, path=p), lambda p: kv_max_surface(pm, path=p)):
        with pytest.raises(GeardynInputError) as err:
            call(tmp_path / bad)
        assert err.value.field == "path"
    assert not any(tmp_path.rglob("*.*"))


def test_uppercase_suffix_is_accepted(ds, tmp_path):
    phase_diagram(ds, path=tmp_path / "phase.PNG")
    assert (tmp_path / "phase.PNG").stat().st_size > 2000


# ------------------------------------------------------------------------ colours

def _collection_with_point(fig, x, y):
    for ax in fig.axes:
        for coll in ax.collections:
            offsets = np.asarray(coll.get_offsets())
            if offsets.size and np.any(np.all(np.isclose(offsets, [x, y]), axis=1)):
                return coll
    raise AssertionError(f"no collection holds the point ({x}, {y})")


def test_bifurcation_points_are_coloured_by_impact_state(bd):
    fig = bifurcation_diagram(bd, pair="12", direction="up")
    sub = bd.sel(direction="up", pair="12")
    for state, target in ((0, "red"), (1, "black"), (2, "blue")):
        where = np.flatnonzero((sub.impact_state.values == state) & (sub.period.values > 0))
        i = where[0]
        x = float(sub.omega.values[i])
        y = float(sub.poincare_x.values[i, 0])
        colour = _collection_with_point(fig, x, y).get_facecolors()[0]
        assert tuple(colour) == pytest.approx(to_rgba(IMPACT_COLORS[state]))
        r, g, b, _ = colour
        if target == "red":
            assert r > 0.7 and g < 0.3 and b < 0.3
        elif target == "blue":
            assert b > 0.7 and r < 0.3
        else:
            assert max(r, g, b) < 0.1


def test_irregular_points_are_grey(bd):
    fig = bifurcation_diagram(bd, pair="12")
    sub = bd.sel(direction="up", pair="12")
    i = int(np.flatnonzero(sub.period.values == 0)[0])
    x, y = float(sub.omega.values[i]), float(sub.poincare_x.values[i, 0])
    colour = _collection_with_point(fig, x, y).get_facecolors()[0]
    assert tuple(colour) == pytest.approx(to_rgba(IRREGULAR_COLOR))


def test_bifurcation_has_one_panel_per_mesh_and_backlash_labels(bd):
    fig = bifurcation_diagram(bd)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    for p in PAIRS:
        assert any(t.endswith(f"gear pair {p}") for t in titles)
    ylabels = [ax.get_ylabel() for ax in fig.axes]
    assert {"$x_{12}$", "$x_{13}$", "$x_{14}$"} <= set(ylabels)
    tick_texts = {t.get_text() for ax in fig.axes for c in ax.child_axes
                  for t in c.get_yticklabels()}
    assert {"$b$", "$-b$"} <= tick_texts


def _regions(labels):
    """(label, first index, length) of each run of equal labels."""
    out = []
    for k, lab in enumerate(labels):
        if k and lab == labels[k - 1]:
            out[-1][2] += 1
        else:
            out.append([lab, k, 1])
    return out


def test_motion_strip_names_wide_regions_only(bd):
    fig = bifurcation_diagram(bd, pair="12", direction="up")
    strip = fig.axes[1]
    regions = _regions(bd["motion"].sel(direction="up", pair="12").values.tolist())
    texts = strip.texts
    assert [t.get_text() for t in texts] == [r[0] for r in regions]     # one label per region, in order
    widest = max(range(len(regions)), key=lambda k: regions[k][2])
    assert texts[widest].get_visible()
    single = [k for k, r in enumerate(regions) if r[2] == 1]
    assert single and not any(texts[k].get_visible() for k in single)   # one-cell regions: coloured only


def test_hysteresis_annotates_each_interval_of_the_pair(bd):
    rows = [(str(p), str(u), str(d)) for p, u, d in zip(bd["coexistence_pair"].values, bd["coexistence_up"].values,
                                                        bd["coexistence_down"].values)]
    for pair in PAIRS:
        fig = hysteresis_diagram(bd, pair=pair)
        texts = [t.get_text() for t in fig.axes[0].texts]
        mine = [r for r in rows if r[0] == pair]
        assert len(texts) == len(mine), (pair, texts, mine)
        for _, up, down in mine:
            assert any(up in t and down in t for t in texts)
        assert "^{\\leftrightarrow}" in fig.axes[0].get_xlabel()


def test_hysteresis_without_intervals(bd):
    fig = hysteresis_diagram(bd.isel(interval=slice(0, 0)), pair="14")
    assert len(fig.axes[0].texts) == 0


# ---------------------------------------------------------------------- phase

def test_phase_diagram_sections_and_title(ds):
    fig = phase_diagram(ds, pair="12")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "$x_{12}$" and ax.get_ylabel() == r"$\dot x_{12}$"
    title = ax.get_title(loc="left")
    assert r"\omega=1.05" in title and "1-1-1" in title
    sub = ds.sel(pair="12")
    n_p = int((sub.crossing_flank == 1).sum())
    n_q = int((sub.crossing_flank == -1).sum())
    sizes = sorted(len(c.get_offsets()) for c in ax.collections)
    assert n_p in sizes and n_q in sizes and sub.sizes["sample"] in sizes
    # drive-flank crossings sit on the drive surface x = +b for mesh 12
    b = float(sub.backlash)
    assert any(np.allclose(np.asarray(c.get_offsets())[:, 0], b) for c in ax.collections
               if len(c.get_offsets()) == n_p)


def test_phase_diagram_into_existing_axes(ds):
    fig = Figure()
    ax = fig.add_subplot()
    out = phase_diagram(ds, pair="13", ax=ax, legend=False)
    assert out is fig and ax.get_xlabel() == "$x_{13}$"


def test_phase_grid_letters_panels(ds):
    fig = phase_grid([ds] * 5, ncols=3)
    lefts = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
    assert [t[:3] for t in lefts] == ["(a)", "(b)", "(c)", "(d)", "(e)"]
    with pytest.raises(GeardynInputError):
        phase_grid([])


def test_time_response_panels(ds):
    fig = time_response(ds, pair="12", periods=3)
    labels = {ax.get_ylabel() for ax in fig.axes}
    assert {"$x_{12}$", "$K_v$", r"$\dot x_{12}$"} <= labels
    kv_ax = next(ax for ax in fig.axes if ax.get_ylabel() == "$K_v$")
    assert kv_ax.get_xlabel() == r"$\tau$"
    assert any(np.allclose(line.get_ydata(), 0.0) for line in kv_ax.lines)


def test_unknown_pair_is_refused(ds, bd):
    with pytest.raises(GeardynInputError) as err:
        phase_diagram(ds, pair="99")
    assert err.value.field == "pair"
    with pytest.raises(GeardynInputError):
        bifurcation_diagram(bd, direction="sideways")


# ------------------------------------------------------------------------- maps

def test_motion_map_legend_lists_labels_present(pm):
    fig = motion_map(pm, pair="12")
    legend = fig.axes[0].get_legend()
    texts = [t.get_text() for t in legend.get_texts()]
    sub = pm.sel(direction="up", pair="12")
    irregular = schema.irregular(sub).ravel()
    labels = sub["motion_nti"].values.ravel()
    for label in set(labels[~irregular].tolist()):
        assert any(label in t for t in texts), (label, texts)
    assert any(t.startswith("irregular") for t in texts) == bool(irregular.any())
    colours = {t.get_text(): h.get_facecolor() for t, h in
               zip(legend.get_texts(), legend.legend_handles)}
    assert colours["1T-0"] == pytest.approx(to_rgba(IMPACT_COLORS[0]))
    assert colours["1T-1"] == pytest.approx(to_rgba(IMPACT_COLORS[1]))
    assert colours["1T-2"] == pytest.approx(to_rgba(IMPACT_COLORS[2]))
    irregular_colour = next(v for k, v in colours.items() if k.startswith("irregular"))
    assert irregular_colour == pytest.approx(to_rgba(IRREGULAR_COLOR))


def test_motion_map_draws_boundaries_between_different_labels(pm, locomotive):
    fig = motion_map(pm, pair="12", annotate=False)
    lines = [c for c in fig.axes[0].collections if c.__class__.__name__ == "LineCollection"]
    assert len(lines) == 1 and len(lines[0].get_segments()) > 0
    # below the first grazing every cell is 1T-0: no boundary at all
    uniform = geardyn.parameter_map(locomotive, options=OPTS, omega=[0.1, 0.15, 0.2], b=[0.5, 1.0])
    assert set(uniform["motion_nti"].sel(pair="12").values.ravel().tolist()) == {"1T-0"}
    fig = motion_map(uniform, pair="12", annotate=False)
    lines = [c for c in fig.axes[0].collections if c.__class__.__name__ == "LineCollection"]
    assert lines == []


def test_motion_map_shades_distinct_per_n_within_family(pm):
    fig = motion_map(pm, pair="12")
    legend = fig.axes[0].get_legend()
    colours = [tuple(h.get_facecolor()) for h in legend.legend_handles]
    assert len(set(colours)) == len(colours)
    labels = [t.get_text() for t in legend.get_texts()]
    families = [parse_motion(t)[1] for t in labels if parse_motion(t)]
    assert families == sorted(families)


def test_map_accepts_direction_dim_and_infers_axes(pm):
    up = pm.sel(direction="up", drop=True)
    both = xr.concat([up, up], dim=xr.DataArray(["up", "down"], dims="direction"))
    both.attrs = {}
    fig = motion_map(both, pair="13", direction="down")
    ax = fig.axes[0]
    assert ax.get_xlabel() == r"$\omega$" and ax.get_ylabel() == "$b$"
    fig = kv_max_map(both, pair="14", direction="up")
    assert any(ax.get_ylabel() == r"$K_{v\max}$" for ax in fig.axes)


def test_bifurcation_diagram_of_a_map_slice(pm):
    """Fig. 7: a parameter-map row is a one-parameter sweep."""
    fig = bifurcation_diagram(pm.sel(b=pm.b.values[0]), pair="12", strip=False)
    assert fig.axes[0].get_xlabel() == r"$\omega$"


def test_failed_runs_are_shown_apart_from_irregular_motion(single_pair):
    """b = 0, eps_n2 = 0.9: the single pair is parametrically unstable near omega = 2 (a real divergence)."""
    broken = geardyn.parameter_map(single_pair, options=OPTS, omega=[0.5, 2.0], b=[0.0, 0.5], eps_n2=0.9)
    assert (broken["status"].values == "diverged").any()
    fig = motion_map(broken, pair="12")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "diverged" in texts


def test_style_does_not_leak_into_global_rcparams(bd):
    import matplotlib as mpl

    before = dict(mpl.rcParams)
    kv_max_diagram(bd)
    assert dict(mpl.rcParams) == before
