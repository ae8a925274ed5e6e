"""Compiled kernels (numba only): plain arrays in, plain arrays out.

tableau.py     Runge-Kutta methods as data (ButcherTableau validates itself)
arguments.py   the three structures every kernel call takes (Problem, Controls, Outputs)
core/          the integration core, compiled once per gear train with its generated equations:
  step.py        one generic explicit RK step, tangent step, error norm, continuous extension
  events.py      clearance surfaces as switching functions, root location on the extension
  observers.py   sections, crossings and impacts, K_v extremes, series, extremes, tangent growth
  drive.py       the loop: constant or adaptive step-size control, event location, status
specialise.py  writes generated equations + core into one cached module and compiles it
"""
