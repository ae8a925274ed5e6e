"""The reduced coordinates of Eq. 11, built by a coordinate transformation.

z = A q with rows: every translation (x_i, y_i), every mesh deformation
x_j = G_j q (transmission error shifted out below), and one rigid-rotation
coordinate h = sum_k m_k u_k / sum_k m_k. In these coordinates the rigid rotation
is cyclic and, for balanced torques, unforced, so its row is dropped:

    z'' = A force - (A Bb) R(z) - (A B) P(z) - e''   (mesh rows)

with the mesh deformation x_j = z_j itself a state variable (the paper's x12, x13,
x14). Every coefficient of Eq. 11, including the cross-mesh couplings that the
paper misprints, comes out of A B.
"""

from __future__ import annotations

import math

import numpy as np

from geardyn.errors import GeardynInputError
from geardyn.model.compiled import CompiledSystem, Layout, sparse_rows


def transformation(system) -> tuple[np.ndarray, list[int], list[int]]:
    """(A, translation indices, rotation indices) for a DimensionlessSystem."""
    coords = system.train.coordinates
    G = system.projection()
    mu = system.inverse_mass()
    trans = [k for k, c in enumerate(coords) if c.kind != "theta"]
    rot = [k for k, c in enumerate(coords) if c.kind == "theta"]
    if len(rot) != len(system.train.meshes) + 1:
        raise GeardynInputError("meshes", len(system.train.meshes),
                                f"the reduced form needs a tree of meshes (n_gears - 1 = {len(rot) - 1})")
    n = len(coords)
    A = np.zeros((n, n))
    for row, k in enumerate(trans):
        A[row, k] = 1.0
    A[len(trans): len(trans) + len(G)] = G
    weights = np.zeros(n)
    weights[rot] = 1.0 / mu[rot]
    A[-1] = weights / weights.sum()
    if abs(np.linalg.det(A)) < 1e-12:
        raise GeardynInputError("meshes", [m.name for m in system.train.meshes],
                                "mesh deformations and rigid rotation are not independent coordinates")
    return A, trans, rot


def reduce(full: CompiledSystem, system) -> CompiledSystem:
    A, trans, _ = transformation(system)
    n, nm = full.n_coord, full.n_mesh
    kept = n - 1
    G = system.projection()
    B = G * system.inverse_mass()[None, :]            # (nm, n): force of mesh j on q''
    AB = (A @ B.T)[:kept].T                           # (nm, kept)
    nb = len(full.bearing_coord)
    Bb = np.zeros((nb, n))
    Bb[np.arange(nb), full.bearing_coord] = 1.0
    ABb = (A @ Bb.T)[:kept].T                          # (nb, kept)
    # the rigid row's forcing vanishes for balanced torques; the kept rows are the model
    force = (A @ full.get("force"))[:kept]
    labels = [full.coordinate_labels[k] for k in trans] + [f"x{m}" for m in full.mesh_labels]
    column = _relayout(full.column, full.layout, kept, force)
    mesh_rows = np.zeros((nm, kept))
    mesh_rows[np.arange(nm), len(trans) + np.arange(nm)] = 1.0
    G_idx, G_val = sparse_rows(mesh_rows)
    B_idx, B_val = sparse_rows(AB)
    bearing_idx, bearing_val = sparse_rows(ABb)
    return CompiledSystem(
        form="reduced", harmonics=full.harmonics,
        coordinate_labels=tuple(labels), mesh_labels=full.mesh_labels,
        mesh_sign=full.mesh_sign,
        bearing_coord=np.array([trans.index(k) for k in full.bearing_coord], dtype=np.int64),
        bearing_idx=bearing_idx, bearing_val=bearing_val, G_idx=G_idx, G_val=G_val,
        B_idx=B_idx, B_val=B_val, te_accel_coord=(len(trans) + np.arange(nm)).astype(np.int64),
        te_in_deformation=0.0, column=column)


def _relayout(column, layout, n_kept, force_kept):
    """The parameter column with the force block resized to the kept coordinates."""
    new = Layout(layout.n_bearing, layout.n_mesh, n_kept, layout.n_stiffness_harmonics, layout.n_te_harmonics)
    out = np.zeros(new.n_rows)
    out[new.omega] = column[layout.omega]
    for name in new.names:
        out[new.block(name)] = force_kept if name == "force" else column[layout.block(name)]
    return out


def to_reduced(state: np.ndarray, system, tau: float) -> np.ndarray:
    """Full state (q, q') at time tau -> reduced state (z, z')."""
    A, trans, _ = transformation(system)
    n = A.shape[0]
    q, qd = state[:n], state[n:]
    omega = system["omega"]
    cs = system._compile_full()      # the state map is the derived form's, whatever the variant
    e, rate = transmission_error(cs, cs.column, tau)
    z, zd = A @ q, A @ qd
    nt, nm = len(trans), len(e)
    z[nt: nt + nm] -= e
    zd[nt: nt + nm] += rate
    return np.concatenate([z[: n - 1], zd[: n - 1]])


def transmission_error(cs: CompiledSystem, column: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """(e, -de/dtau) of every mesh at time tau, from a parameter column (any harmonic count).

    e = sum_h (a_h cos h theta - b_h sin h theta), theta = omega tau + psi, with the
    coefficient blocks of compiled.Layout; the TE's rate enters the deformation rate as +(-de/dtau).
    """
    lay = cs.layout
    omega = float(column[lay.omega])
    pc, ps = column[lay.block("phase_cos")], column[lay.block("phase_sin")]
    c1 = np.cos(omega * tau) * pc - np.sin(omega * tau) * ps
    s1 = np.sin(omega * tau) * pc + np.cos(omega * tau) * ps
    a1 = column[lay.block("te_amplitude")]
    if lay.n_te_harmonics == 1:
        return a1 * c1, a1 * omega * s1
    theta = np.arctan2(s1, c1)
    e = np.zeros_like(a1)
    rate = np.zeros_like(a1)
    for h in range(1, lay.n_te_harmonics + 1):
        a = a1 if h == 1 else column[lay.block(f"te_cos_{h}")]
        b = column[lay.block(f"te_sin_{h}")]
        e += a * np.cos(h * theta) - b * np.sin(h * theta)
        rate += omega * h * (a * np.sin(h * theta) + b * np.cos(h * theta))
    return e, rate
