"""The integration core: templates compiled once per gear train with its generated equations.

These modules are plain Python that call the generated `rhs`, `jvp`, `engagement` and
`observe` and read the generated layout constants (N_MESH, ...). They are never run as
they are: kernels/specialise.py writes them, after the equations, into one module per
gear train and compiles that module with numba.
"""
