"""Every figure renders from real producer outputs (simulate, bifurcation, parameter_map),
and its colours follow the typed motion of the data (schema), not re-parsed labels."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgba

import geardyn
from geardyn import plots, schema
from geardyn.plots._common import FAILED_COLOR, IMPACT_COLORS, IRREGULAR_COLOR

OPTS = geardyn.SolverOptions(transient_max=32, max_period=8, record_min=8, samples=8)


@pytest.fixture(scope="module")
def outputs(single_pair):
    omegas = np.linspace(0.6, 1.6, 6)
    # one point forced to diverge (b = 0, eps = 0.9: parametrically unstable near omega = 1 and 2)
    return {
        "run": geardyn.simulate(single_pair, 1.05, transient=20, periods=4),
        "sweep": geardyn.bifurcation(single_pair, "omega", omegas, "both", options=OPTS),
        "unstable": geardyn.bifurcation(single_pair, "omega", [0.5, 2.0], options=OPTS, b=0, eps_n2=0.9),
        "map": geardyn.parameter_map(single_pair, direction="both", options=OPTS, omega=omegas, b=[0.6, 1.0]),
    }


def test_every_figure_renders_from_producer_outputs(outputs, tmp_path):
    run, sweep, pm = outputs["run"], outputs["sweep"], outputs["map"]
    figures = {
        "phase": plots.phase_diagram(run, pair="12"),
        "grid": plots.phase_grid([run, run], pair="12", ncols=2),
        "time": plots.time_response(run, pair="12"),
        "bifurcation": plots.bifurcation_diagram(sweep, direction="up"),
        "kv": plots.kv_max_diagram(sweep),
        "hysteresis": plots.hysteresis_diagram(sweep, pair="12"),
        "motion_map": plots.motion_map(pm, pair="12"),
        "kv_map": plots.kv_max_map(pm, pair="12"),
        "surface": plots.kv_max_surface(pm, pair="12"),
        "stack": plots.bifurcation_stack(pm, pair="12"),
    }
    for name, fig in figures.items():
        path = tmp_path / f"{name}.png"
        fig.savefig(path)
        assert path.stat().st_size > 5000, name


def _strip_colours(fig):
    strip = fig.axes[1]
    return [tuple(np.round(p.get_facecolor(), 3)) for p in strip.patches]


def test_strip_colours_follow_the_typed_motion(outputs):
    sweep = outputs["sweep"].sel(direction="up", pair="12")
    fig = plots.bifurcation_diagram(outputs["sweep"], direction="up")
    # expected: one region per run of equal labels, coloured by I (or grey when irregular)
    labels = sweep["motion"].values.tolist()
    irregular = schema.irregular(sweep)
    expected = []
    for k, lab in enumerate(labels):
        if k and lab == labels[k - 1]:
            continue
        colour = IRREGULAR_COLOR if irregular[k] else IMPACT_COLORS[int(sweep["impact_state"].values[k])]
        expected.append(tuple(np.round(to_rgba(colour), 3)))
    assert _strip_colours(fig) == expected


def test_failed_points_are_drawn_as_failed(outputs):
    ds = outputs["unstable"]
    assert ds["status"].values.tolist() == [["ok", "diverged"]]
    fig = plots.bifurcation_diagram(ds, direction="up")
    colours = _strip_colours(fig)
    assert colours[-1] == tuple(np.round(to_rgba(FAILED_COLOR), 3))
    texts = [t.get_text() for t in fig.axes[1].texts]
    assert texts == ["1-0-0", "diverged"]


def test_motion_map_legend_is_the_data(outputs):
    pm = outputs["map"].sel(direction="up", pair="12")
    fig = plots.motion_map(outputs["map"], pair="12")
    texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    regular = {f"{n}T-{i}" for n, i, irr in zip(pm["period"].values.ravel(), pm["impact_state"].values.ravel(),
                                                schema.irregular(pm).ravel()) if not irr}
    assert regular and regular <= set(texts)
    assert ("irregular" in " ".join(texts)) == bool(schema.irregular(pm).any())


def _bboxes_overlap(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_engineering_kn_axis_clears_the_colour_bar(outputs, tmp_path):
    """K_vmax map with engineering axes: the kN scale sits outside the colour bar's ticks
    and label (they overlapped when it was set a fixed 14 pt outward)."""
    from geardyn.cli.common import save_engineering

    fig = plots.kv_max_map(outputs["map"], pair="12")
    save_engineering(fig, tmp_path / "kv.png", geardyn.load("single-pair"))
    cbar = fig.axes[1]
    (kn,) = [c for c in cbar.child_axes if "kN" in c.get_ylabel()]
    fig.draw_without_rendering()                 # the layout as saved, measured at the figure's dpi
    renderer = fig._get_renderer()

    def extents(ax):
        lo, hi = sorted(ax.get_ylim())
        ticks = [label.get_window_extent(renderer) for tick, label in zip(ax.get_yticks(), ax.get_yticklabels())
                 if lo <= tick <= hi and label.get_visible() and label.get_text()]
        return [ax.yaxis.label.get_window_extent(renderer)] + ticks

    own, theirs = extents(cbar), extents(kn)
    assert len(own) > 2 and len(theirs) > 2
    assert not any(_bboxes_overlap(a, b) for a in own for b in theirs)
    assert min(b.x0 for b in theirs) > max(a.x1 for a in own)          # the kN scale is right of the bar's
    assert max(b.x1 for b in theirs) <= fig.bbox.x1 + 1                 # and inside the figure


def test_sweep_over_backlash_draws_its_clearance_and_micrometres(single_pair, tmp_path):
    """A sweep over b: +-b drawn along the sweep (the diagram failed on a varying backlash),
    and the engineering axes put the half backlash in um on top."""
    from geardyn.cli.common import save_engineering

    sweep = geardyn.bifurcation(single_pair, "b", [0.4, 0.8], options=OPTS, omega=0.8)
    fig = plots.bifurcation_diagram(sweep, direction="up")
    ax = fig.axes[0]
    dashed = [line for line in ax.get_lines() if line.get_linestyle() not in ("None", "", " ")]
    curves = sorted(tuple(np.round(line.get_ydata(), 12)) for line in dashed)
    assert curves == [(-0.4, -0.8), (0.4, 0.8)]
    save_engineering(fig, tmp_path / "b.png", single_pair)
    (top,) = [c for c in ax.child_axes if "backlash" in c.get_xlabel()]
    np.testing.assert_allclose(top.get_xlim(), np.array(ax.get_xlim()) * single_pair.nominal_length * 1e6,
                               rtol=1e-12)
