"""Figures of geardyn.plots: single runs from simulate itself; sweeps and maps on small synthetic
datasets with controlled regimes (every figure also renders from real producer outputs in
test_plots_producers.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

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


# ----------------------------------------------------------------- synthetic data

def _regime(w: float) -> tuple[str, int, int]:
    """(n-p-q motion, period, impact state) of a made-up sweep over omega."""
    if w < 0.9:
        return "1-0-0", 1, 0
    if w < 1.3:
        return "1-1-0", 1, 1
    if w < 1.6:
        return "chaos", 0, 1
    if w < 2.0:
        return "2-2-0", 2, 1
    if w < 2.4:
        return "1-1-1", 1, 2
    return "1-1-0", 1, 1


def make_bifurcation(n_param: int = 40, n_sample: int = 8, seed: int = 0) -> xr.Dataset:
    rng = np.random.default_rng(seed)
    omega = np.linspace(0.5, 3.1, n_param)
    dirs = ["up", "down"]
    nd, npair = len(dirs), len(PAIRS)
    px = np.full((nd, n_param, npair, n_sample), np.nan)
    period = np.zeros((nd, n_param, npair), dtype=int)
    imp = np.zeros((nd, n_param, npair), dtype=int)
    motion = np.empty((nd, n_param, npair), dtype=object)
    nti = np.empty((nd, n_param, npair), dtype=object)
    drive = np.zeros((nd, n_param, npair), dtype=int)
    back = np.zeros((nd, n_param, npair), dtype=int)
    kv = np.zeros((nd, n_param, npair))
    for d in range(nd):
        for i, w in enumerate(omega):
            mot, per, state = _regime(w)
            if d == 1 and 0.9 <= w < 1.0:  # down sweep keeps the impact motion longer
                mot, per, state = "1-1-0", 1, 1
            for k in range(npair):
                sign = 1.0 if k == 0 else -1.0
                base = sign * (1.3 + 0.4 * np.sin(w)) * (1 + 0.1 * k)
                if per == 0:
                    px[d, i, k] = base + rng.normal(0, 0.4, n_sample)
                else:
                    px[d, i, k, :per] = base + 0.3 * np.arange(per)
                period[d, i, k] = per
                imp[d, i, k] = state
                motion[d, i, k] = mot
                if per:
                    _, p, q = (int(c) for c in mot.split("-"))
                    drive[d, i, k], back[d, i, k] = p, q
                    nti[d, i, k] = f"{per}T-{state}"
                else:
                    nti[d, i, k] = "chaos"
                kv[d, i, k] = 0.6 + 0.8 * state + 0.1 * k + 0.05 * np.cos(3 * w)
    status = np.full((nd, n_param), "ok", dtype=object)
    status[0, -1] = "diverged"
    px[0, -1] = np.nan
    kv[0, -1] = np.nan
    return xr.Dataset(
        {
            "poincare_x": (("direction", "omega", "pair", "sample"), px),
            "period": (("direction", "omega", "pair"), period),
            "impacts_drive": (("direction", "omega", "pair"), drive),
            "impacts_back": (("direction", "omega", "pair"), back),
            "impact_state": (("direction", "omega", "pair"), imp),
            "motion": (("direction", "omega", "pair"), motion.astype(str)),
            "motion_nti": (("direction", "omega", "pair"), nti.astype(str)),
            "lyapunov": (("direction", "omega"), rng.normal(-0.1, 0.05, (nd, n_param))),
            "kv_max": (("direction", "omega", "pair"), kv),
            "status": (("direction", "omega"), status.astype(str)),
            "backlash": (("pair",), np.ones(npair)),
            "coexistence_start": (("interval",), np.array([0.9, 1.7])),
            "coexistence_end": (("interval",), np.array([1.0, 1.75])),
            "coexistence_pair": (("interval",), np.array(["12", "13"])),
            "coexistence_up": (("interval",), np.array(["1-0-0", "2-2-0"])),
            "coexistence_down": (("interval",), np.array(["1-1-0", "2-1-0"])),
        },
        coords={"direction": dirs, "omega": omega, "pair": PAIRS,
                "sample": np.arange(n_sample)},
        attrs={"parameter": "omega", "system": "synthetic"},
    )


def _map_label(w: float, b: float) -> tuple[str, int, int]:
    """(nT-I, period, impact state) of a made-up (omega, b) plane."""
    if w < 0.8:
        return "1T-0", 1, 0
    if b < 0.3 and w < 1.5:
        return "1T-2", 1, 2
    if 1.5 <= w < 1.9 and b > 0.5:
        return "chaos", 0, 1
    if 1.9 <= w < 2.4:
        return ("2T-1", 2, 1) if b > 0.4 else ("4T-2", 4, 2)
    if w >= 2.7:
        return "1T-0", 1, 0
    return "1T-1", 1, 1


def make_map(nx: int = 24, ny: int = 6, n_sample: int = 4) -> xr.Dataset:
    omega = np.linspace(0.1, 3.1, nx)
    b = np.linspace(0.05, 1.0, ny)
    npair = len(PAIRS)
    nti = np.empty((ny, nx, npair), dtype=object)
    period = np.zeros((ny, nx, npair), dtype=int)
    imp = np.zeros((ny, nx, npair), dtype=int)
    kv = np.zeros((ny, nx, npair))
    px = np.full((ny, nx, npair, n_sample), np.nan)
    rng = np.random.default_rng(1)
    for i, bb in enumerate(b):
        for j, w in enumerate(omega):
            lab, per, state = _map_label(w, bb)
            for k in range(npair):
                nti[i, j, k], period[i, j, k], imp[i, j, k] = lab, per, state
                kv[i, j, k] = 0.5 + 0.7 * state + 0.2 * np.sin(w) + 0.3 * (1 - bb)
                base = (1.0 + bb) * (1 + 0.3 * np.sin(w))
                if per:
                    px[i, j, k, :min(per, n_sample)] = base + 0.2 * np.arange(min(per, n_sample))
                else:
                    px[i, j, k] = base + rng.normal(0, 0.3, n_sample)
    status = np.full((ny, nx), "ok", dtype="<U16")
    return xr.Dataset(
        {
            "motion_nti": (("b", "omega", "pair"), nti.astype(str)),
            "period": (("b", "omega", "pair"), period),
            "impact_state": (("b", "omega", "pair"), imp),
            "kv_max": (("b", "omega", "pair"), kv),
            "poincare_x": (("b", "omega", "pair", "sample"), px),
            "status": (("b", "omega"), status.astype(str)),
        },
        coords={"omega": omega, "b": b, "pair": PAIRS, "sample": np.arange(n_sample)},
        attrs={"x_parameter": "omega", "y_parameter": "b"},
    )


@pytest.fixture(scope="module")
def bd() -> xr.Dataset:
    return make_bifurcation()


@pytest.fixture(scope="module")
def ds(locomotive) -> xr.Dataset:
    """A real simulate output: the paper's Fig. 8 point (mesh 12 in 1-1-1)."""
    import geardyn

    run = geardyn.simulate(locomotive, 1.05, b=0.35, periods=8)
    assert run["motion"].values.tolist()[0] == "1-1-1"
    return run


@pytest.fixture(scope="module")
def pm() -> xr.Dataset:
    return make_map()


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


def test_motion_strip_names_wide_regions_only(bd):
    fig = bifurcation_diagram(bd, pair="12")
    visible = [t.get_text() for ax in fig.axes for t in ax.texts if t.get_visible()]
    hidden = [t.get_text() for ax in fig.axes for t in ax.texts if not t.get_visible()]
    assert "1-0-0" in visible and "1-1-1" in visible
    assert "diverged" in hidden  # one-cell region: coloured, not labelled


def test_hysteresis_annotates_each_interval_of_the_pair(bd):
    fig = hysteresis_diagram(bd, pair="12")
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert any("1-0-0" in t and "1-1-0" in t for t in texts)
    assert not any("2-1-0" in t for t in texts)  # that interval belongs to pair 13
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
    present = set(np.unique(pm.motion_nti.sel(pair="12").values))
    for label in present:
        assert any(label in t for t in texts), (label, texts)
    assert any(t.startswith("irregular") for t in texts)
    colours = {t.get_text(): h.get_facecolor() for t, h in
               zip(legend.get_texts(), legend.legend_handles)}
    assert colours["1T-0"] == pytest.approx(to_rgba(IMPACT_COLORS[0]))
    assert colours["1T-1"] == pytest.approx(to_rgba(IMPACT_COLORS[1]))
    assert colours["1T-2"] == pytest.approx(to_rgba(IMPACT_COLORS[2]))
    irregular = next(v for k, v in colours.items() if k.startswith("irregular"))
    assert irregular == pytest.approx(to_rgba(IRREGULAR_COLOR))


def test_motion_map_draws_boundaries_between_different_labels(pm):
    fig = motion_map(pm, pair="12", annotate=False)
    lines = [c for c in fig.axes[0].collections if c.__class__.__name__ == "LineCollection"]
    assert len(lines) == 1 and len(lines[0].get_segments()) > 0
    uniform = pm.copy()
    uniform["motion_nti"] = xr.full_like(pm.motion_nti, "1T-0")
    uniform["period"] = xr.ones_like(pm.period)
    uniform["impact_state"] = xr.zeros_like(pm.impact_state)   # plots read the typed motion, not the label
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
    both = xr.concat([pm, pm], dim=xr.DataArray(["up", "down"], dims="direction"))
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


def test_failed_runs_are_shown_apart_from_irregular_motion(pm):
    broken = pm.copy(deep=True)
    broken["status"][0, 0] = "diverged"
    fig = motion_map(broken, pair="12")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "diverged" in texts


def test_style_does_not_leak_into_global_rcparams(bd):
    import matplotlib as mpl

    before = dict(mpl.rcParams)
    kv_max_diagram(bd)
    assert dict(mpl.rcParams) == before
