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
