"""Publication figures (matplotlib, no pyplot state), one module per figure family.

Every function takes the xarray Datasets produced by the simulation / sweep layers,
returns the :class:`matplotlib.figure.Figure` and, given ``path``, saves it as PNG
(200 dpi), SVG or PDF according to the suffix.

- :mod:`geardyn.plots.bifurcation`: Fig. 2 (bifurcation, K_vmax), Fig. 3 (hysteresis), Fig. 7
- :mod:`geardyn.plots.phase`: Fig. 4 (phase diagrams + Poincare sections), Fig. 8
- :mod:`geardyn.plots.maps`: Fig. 5 (motion domains, stacked diagrams), Fig. 6 (K_vmax)
- :mod:`geardyn.plots.runup`: run-up envelope and Campbell diagram

Colours: impact state I=0 red, I=1 black, I=2 blue; irregular motion grey.
"""

from geardyn.plots._common import (
    engineering_axes,
    IMPACT_COLORS,
    IRREGULAR_COLOR,
    STYLE,
    motion_color,
    nti_color,
)
from geardyn.plots.bifurcation import bifurcation_diagram, hysteresis_diagram, kv_max_diagram
from geardyn.plots.maps import bifurcation_stack, kv_max_map, kv_max_surface, motion_map
from geardyn.plots.phase import phase_diagram, phase_grid, time_response
from geardyn.plots.runup import runup_figure

__all__ = [
    "bifurcation_diagram",
    "kv_max_diagram",
    "hysteresis_diagram",
    "phase_diagram",
    "phase_grid",
    "time_response",
    "motion_map",
    "kv_max_map",
    "kv_max_surface",
    "bifurcation_stack",
    "runup_figure",
    "engineering_axes",
    "IMPACT_COLORS",
    "IRREGULAR_COLOR",
    "STYLE",
    "motion_color",
    "nti_color",
]
