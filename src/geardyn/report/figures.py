"""The paper's figures from a Study, each with engineering-unit axes beside the
dimensionless ones (input speed in rpm, displacement in um, K_v as force in N)."""

from __future__ import annotations

from pathlib import Path

from geardyn import plots

# Paper captions, shown beside our figures in the report.
CAPTIONS = {
    "fig2_bifurcation": "Figure 2(a-c). Global bifurcation diagrams of gear pairs 12, 13 and 14.",
    "fig2d_kvmax": "Figure 2(d). Maximum dynamic load coefficient K_vmax of gear pairs 12, 13 and 14.",
    "fig3_hysteresis": "Figure 3. Transitions between 1-0-0 motion and 1-1-0 motion (up and down sweeps).",
    "fig3_branch": "Figure 3 (continued). The whole period-1 branch through the same window (continuation): "
                   "stable solid, unstable dashed, the located grazings, saddle-nodes and period doublings "
                   "marked, over the up/down sweep points (grey).",
    "fig4_phase": "Figure 4. Phase diagrams with Poincare points of gear pair 12: (a) omega=0.5, 1-0-0; (b) 0.7164 "
                  "grazing; (c) 0.75, 1-1-0; (d) 1.6 chaos; (e) 1.89, 2-2-0; (f) 2.05, 4-4-0; (g) 2.8 chaos; "
                  "(h) 2.856, 16-12-0; (i) 3.1, 1-1-0.",
    "fig5a_stack": "Figure 5(a). Bifurcation diagrams of x12 for the b values of the (omega, b) plane.",
    "fig5b_motion_12": "Figure 5(b). Distribution domains of impact motions for gear pair 12.",
    "fig5c_motion_13": "Figure 5(c). Distribution domains of impact motions for gear pair 13.",
    "fig5d_motion_14": "Figure 5(d). Distribution domains of impact motions for gear pair 14.",
    "fig6_kvmax_surface": "Figure 6. K_vmax of gear pair 12 in the (omega, b) parameter-state space.",
    "fig6_kvmax_map": "Figure 6 (as a map). K_vmax of gear pair 12 over (omega, b).",
    "fig7_b0.2": "Figure 7(a). Bifurcation diagram of x12 at b = 0.2.",
    "fig7_b0.35": "Figure 7(b). Bifurcation diagram of x12 at b = 0.35.",
    "fig7_b0.75": "Figure 7(c). Bifurcation diagram of x12 at b = 0.75.",
    "fig8_response": "Figure 8. 1-1-1 motion at b = 0.35, omega = 1.05: (a) phase diagram; (b) x12(tau); (c) K_v(tau).",
}


def save(fig, study, path: Path) -> Path:
    """The figure with engineering-unit axes (plots.engineering_axes), written to `path`."""
    from geardyn.io import save_figure

    u = study.units
    plots.engineering_axes(fig, u["input_rpm_per_omega"], u["um_per_x"], u["newton_per_kv"])
    save_figure(fig, path, dpi=200 if path.suffix == ".png" else None)    # atomic, marked as geardyn's
    return path


def make_figures(study, out: Path, fmt: str = "png") -> dict[str, Path]:
    """Write every figure into `out`; returns name -> path."""
    out.mkdir(parents=True, exist_ok=True)
    made: dict[str, Path] = {}

    def emit(name, fig):
        made[name] = save(fig, study, out / f"{name}.{fmt}")

    emit("fig2_bifurcation", plots.bifurcation_diagram(study.fig2, direction="up"))
    emit("fig2d_kvmax", plots.kv_max_diagram(study.fig2))
    window = study.fig3.sel(omega=slice(study.fig3.attrs.get("window_start", None), None))
    emit("fig3_hysteresis", plots.hysteresis_diagram(window, pair="12"))
    if study.branch is not None:
        from geardyn.plots.branches import branch_diagram

        emit("fig3_branch", branch_diagram(study.branch, pair="12", sweep=window))
    emit("fig4_phase", plots.phase_grid([study.fig4[w] for w in sorted(study.fig4)], pair="12", ncols=3))
    emit("fig5a_stack", plots.bifurcation_stack(study.maps, pair="12"))
    from geardyn.plots.branches import motion_map_with_curves

    for pair, letter in (("12", "b"), ("13", "c"), ("14", "d")):
        # the boundary curves (bifurcation_curve of the located grazing of 12 and the saddle-nodes)
        # over the brute-force domains; the curves are the whole system's, drawn on every mesh's map
        emit(f"fig5{letter}_motion_{pair}", motion_map_with_curves(study.maps, study.curves, pair=pair)
             if study.curves else plots.motion_map(study.maps, pair=pair))
    emit("fig6_kvmax_surface", plots.kv_max_surface(study.maps, pair="12"))
    emit("fig6_kvmax_map", plots.kv_max_map(study.maps, pair="12"))
    for b, ds in study.fig7.items():
        emit(f"fig7_b{b:g}", plots.bifurcation_diagram(ds, pair="12", direction="up"))
    emit("fig8_response", plots.time_response(study.fig8, pair="12"))
    return made
