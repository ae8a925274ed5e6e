"""geardyn: nonlinear dynamics of multi-shaft gear transmissions.

The verbs over a system (see docs/index.md):

    system = geardyn.load("locomotive")             # or a gear-train TOML file
    run = geardyn.simulate(system, omega=1.05)       # one operating point -> xarray.Dataset
    diagram = geardyn.bifurcation(system, "omega", values, direction="both")
    plane = geardyn.parameter_map(system, omega=omegas, b=backlashes, store="map.zarr")
    census = geardyn.attractors(system, omega=0.576, samples=1000)   # coexisting attractors, basin fractions
    ramp = geardyn.runup(system, 0.1, 3.1, rate=1e-4)   # speed ramp: envelope, impacts, Campbell spectra
"""

__version__ = "0.1.0"

from geardyn.errors import GeardynInputError
from geardyn.model import Bearing, DimensionlessSystem, Gear, GearTrain, Mesh, load
from geardyn.options import GeardynOptionWarning, SolverConfig, SolverOptions
from geardyn.schema import Motion, MotionKind, RunFailed, Status
from geardyn.analysis.simulate import simulate
from geardyn.sweeps.bifurcation import bifurcation
from geardyn.sweeps.parameter_map import parameter_map
from geardyn.analysis.orbits import periodic_orbit
from geardyn.analysis.branches import bifurcation_curve, cascade, continuation, period_doubling_branch
from geardyn.analysis.basins import attractors, basin_fractions, basins
from geardyn.analysis.runup import runup

__all__ = ["GeardynInputError", "Bearing", "DimensionlessSystem", "Gear", "GearTrain", "Mesh", "SolverConfig",
           "load", "simulate", "bifurcation", "parameter_map", "periodic_orbit", "continuation",
           "period_doubling_branch", "cascade", "bifurcation_curve", "attractors", "basins",
           "basin_fractions", "runup", "__version__"]
# the one front end (geardyn.options, geardyn.schema)
__all__ += ["GeardynOptionWarning", "Motion", "MotionKind", "RunFailed", "SolverOptions", "Status"]
