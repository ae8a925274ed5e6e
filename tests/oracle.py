"""An independent numpy model of a compiled system: the test oracle of the generated kernels.

The equations of geardyn/model/compiled.py written densely (matrices from the sparse
rows, numpy operations), sharing nothing with the code generator or the kernels. Used by
the kernel tests and by benchmarks/bench_kernels.py (solve_ivp on the same equations).
"""

from __future__ import annotations

import math

import numpy as np


def dense_rows(idx: np.ndarray, val: np.ndarray, rows: int, cols: int) -> np.ndarray:
    out = np.zeros((rows, cols))
    np.add.at(out, (np.repeat(np.arange(rows), idx.shape[1]), idx.ravel()), val.ravel())
    return out


class NumpyModel:
    """f(tau, y), its Jacobian and the observed mesh quantities of one member, in numpy."""

    def __init__(self, compiled, column: np.ndarray | None = None):
        self.compiled = compiled
        column = compiled.column if column is None else np.asarray(column, dtype=float)
        layout = compiled.layout
        nc, nm, nb = compiled.n_coord, compiled.n_mesh, len(compiled.bearing_coord)
        self.nc, self.nm, self.nb = nc, nm, nb
        self.G = dense_rows(compiled.G_idx, compiled.G_val, nm, nc)
        self.BT = dense_rows(compiled.B_idx, compiled.B_val, nm, nc).T.copy()
        self.BbT = dense_rows(compiled.bearing_idx, compiled.bearing_val, nb, nc).T.copy()
        block = {name: column[layout.block(name)].copy() for name in layout.names}
        self.kb, self.cb, self.gb = block["bearing_stiffness"], block["bearing_damping"], block["bearing_gap"]
        self.km, self.cm, self.gm = block["mesh_stiffness"], block["mesh_damping"], block["mesh_gap"]
        self.eps, self.te = block["mesh_variation"], block["te_amplitude"]
        self.pc, self.ps, self.force = block["phase_cos"], block["phase_sin"], block["force"]
        self.omega = float(column[layout.omega])
        self.ted = float(compiled.te_in_deformation)
        self.bc = compiled.bearing_coord
        self.te_rows = compiled.te_accel_coord >= 0
        self.te_coord = compiled.te_accel_coord[self.te_rows]
        # Fourier series (h, mesh): A cos(h theta + phi) = a cos(h theta) - b sin(h theta)
        self.k_a, self.k_b = self._series(block, "stiffness", "mesh_variation", layout.n_stiffness_harmonics)
        self.e_a, self.e_b = self._series(block, "te", "te_amplitude", layout.n_te_harmonics)
        self.h_k = np.arange(1, self.k_a.shape[0] + 1)[:, None]
        self.h_e = np.arange(1, self.e_a.shape[0] + 1)[:, None]

    @staticmethod
    def _series(block, name, first, n):
        a = [block[first]] + [block[f"{name}_cos_{h}"] for h in range(2, n + 1)]
        b = [block[f"{name}_sin_{h}"] if n >= 2 else np.zeros_like(block[first]) for h in range(1, n + 1)]
        return np.array(a), np.array(b)

    def _angle(self, tau):
        return self.omega * tau + np.arctan2(self.ps, self.pc)

    def stiffness_factor(self, tau):
        t = self.h_k * self._angle(tau)[None, :]
        return 1.0 + (self.k_a * np.cos(t) - self.k_b * np.sin(t)).sum(axis=0)

    def transmission_error(self, tau):
        """e, de/dtau and d2e/dtau2 of every mesh."""
        t = self.h_e * self._angle(tau)[None, :]
        w = self.h_e * self.omega
        e = (self.e_a * np.cos(t) - self.e_b * np.sin(t)).sum(axis=0)
        de = (-w * (self.e_a * np.sin(t) + self.e_b * np.cos(t))).sum(axis=0)
        dde = (-w ** 2 * (self.e_a * np.cos(t) - self.e_b * np.sin(t))).sum(axis=0)
        return e, de, dde

    @staticmethod
    def dead_zone(x, gap):
        return x - np.clip(x, -gap, gap)

    def _phase(self, tau):
        c0, s0 = math.cos(self.omega * tau), math.sin(self.omega * tau)
        return c0 * self.pc - s0 * self.ps, s0 * self.pc + c0 * self.ps

    def mesh(self, tau, y):
        """(x, v, K_v) of every mesh."""
        pos, vel = y[: self.nc], y[self.nc:]
        e, de, _ = self.transmission_error(tau)
        x = self.G @ pos - self.ted * e
        v = self.G @ vel - self.ted * de
        force = self.km * self.stiffness_factor(tau) * self.dead_zone(x, self.gm) + self.cm * v
        return x, v, force / self.km

    def __call__(self, tau, y):
        pos, vel = y[: self.nc], y[self.nc:]
        x, v, kv = self.mesh(tau, y)
        bearing = self.kb * self.dead_zone(pos[self.bc], self.gb) + self.cb * vel[self.bc]
        acc = self.force - self.BbT @ bearing - self.BT @ (kv * self.km)
        acc[self.te_coord] -= self.transmission_error(tau)[2][self.te_rows]
        return np.concatenate([vel, acc])

    def jacobian(self, tau, y):
        """df/dy, away from the clearance surfaces (the dead zone's slope is 0 or 1)."""
        nc = self.nc
        x, _, _ = self.mesh(tau, y)
        engaged_mesh = (np.abs(x) > self.gm).astype(float)
        engaged_bearing = (np.abs(y[self.bc]) > self.gb).astype(float)
        dmesh_dpos = (self.km * self.stiffness_factor(tau) * engaged_mesh)[:, None] * self.G
        dmesh_dvel = self.cm[:, None] * self.G
        E = np.zeros((self.nb, nc))
        E[np.arange(self.nb), self.bc] = 1.0
        dacc_dpos = -self.BT @ dmesh_dpos - self.BbT @ ((self.kb * engaged_bearing)[:, None] * E)
        dacc_dvel = -self.BT @ dmesh_dvel - self.BbT @ (self.cb[:, None] * E)
        J = np.zeros((2 * nc, 2 * nc))
        J[:nc, nc:] = np.eye(nc)
        J[nc:, :nc] = dacc_dpos
        J[nc:, nc:] = dacc_dvel
        return J
