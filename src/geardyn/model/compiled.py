"""The model as plain arrays: the only thing the numba kernels ever see.

Equations, in dimensionless time tau and for every member of an ensemble:

    x_j   = sum_w G_val[j,w] p[G_idx[j,w]] - te_in_deformation * e_j cos(phase_j)
    v_j   = sum_w G_val[j,w] v[G_idx[j,w]] + te_in_deformation * e_j omega sin(phase_j)
    P_j   = khat_j (1 + eps_j cos(phase_j)) f(x_j, b_j) + c2hat_j v_j     (mesh force / (K_ref b_c))
    R_i   = kb_i f(p[bearing_coord_i], bb_i) + cb2_i v[bearing_coord_i]    (bearing force / own mass)
    p''_k = force_k - sum_i R_i Bb_val[i,.]  - sum_j P_j B_val[j,.]  + TE acceleration of reduced rows

with phase_j = omega tau + psi_j. The 12-coordinate form and the reduced (Eq. 11)
form are two sets of these arrays (see reduced.py); the kernels do not know which.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Layout:
    """Row offsets of the per-member parameter block (shape (n_rows, n_members)).

    The base blocks (NAMES) come first, in this order, for every system. A Fourier
    series of the mesh excitation with more than one harmonic adds its coefficient
    blocks after `force`, each one row per mesh (see `harmonic_names`):

        stiffness_sin_1, stiffness_cos_2, stiffness_sin_2, ...   (n_stiffness_harmonics >= 2)
        te_sin_1, te_cos_2, te_sin_2, ...                         (n_te_harmonics >= 2)

    with `*_cos_h` = A_h cos(phi_h) and `*_sin_h` = A_h sin(phi_h) of the term
    A_h cos(h theta + phi_h); the first harmonic's cosine coefficient is the base block
    (`mesh_variation`, `te_amplitude`). With one harmonic each (the default) there are
    no extra blocks, and the column is the one of the single-harmonic model.
    """

    n_bearing: int
    n_mesh: int
    n_coord: int
    n_stiffness_harmonics: int = 1
    n_te_harmonics: int = 1

    NAMES = ("bearing_stiffness", "bearing_damping", "bearing_gap", "mesh_stiffness", "mesh_damping",
             "mesh_gap", "mesh_variation", "te_amplitude", "phase_cos", "phase_sin", "force")

    @property
    def omega(self):
        return 0

    @property
    def harmonic_names(self) -> tuple[str, ...]:
        """The extra blocks of the multi-harmonic series, in column order (empty by default)."""
        out: list[str] = []
        for series, n in (("stiffness", self.n_stiffness_harmonics), ("te", self.n_te_harmonics)):
            if n >= 2:
                out.append(f"{series}_sin_1")
                for h in range(2, n + 1):
                    out += [f"{series}_cos_{h}", f"{series}_sin_{h}"]
        return tuple(out)

    @property
    def names(self) -> tuple[str, ...]:
        """Every block, in column order."""
        return self.NAMES + self.harmonic_names

    @property
    def sizes(self):
        nb, nm = self.n_bearing, self.n_mesh
        return (nb, nb, nb, nm, nm, nm, nm, nm, nm, nm, self.n_coord) + (nm,) * len(self.harmonic_names)

    def block(self, name: str) -> slice:
        names = self.names
        if name not in names:
            raise KeyError(f"no parameter block {name!r} in this layout (blocks: {', '.join(names)})")
        index = names.index(name)
        sizes = self.sizes
        start = 1 + sum(sizes[:index])
        return slice(start, start + sizes[index])

    @property
    def n_rows(self) -> int:
        return 1 + sum(self.sizes)


@dataclass(frozen=True)
class CompiledSystem:
    """Structure (shared by all members) plus one member's parameter column."""

    form: str                     # "full" or "reduced"
    coordinate_labels: tuple[str, ...]
    mesh_labels: tuple[str, ...]
    mesh_sign: np.ndarray         # +1 if the static load is positive (drive flank x = +b)
    bearing_coord: np.ndarray     # (nb,) int
    bearing_idx: np.ndarray       # (nb, Wb) int
    bearing_val: np.ndarray       # (nb, Wb)
    G_idx: np.ndarray             # (nm, Wg) int
    G_val: np.ndarray             # (nm, Wg)
    B_idx: np.ndarray             # (nm, Wm) int
    B_val: np.ndarray             # (nm, Wm)
    te_accel_coord: np.ndarray    # (nm,) int, -1 where the TE acceleration does not enter
    te_in_deformation: float      # 1.0 full form, 0.0 reduced form
    column: np.ndarray            # (n_rows,) parameters of this system
    harmonics: tuple[int, int] = (1, 1)   # harmonics of the stiffness and TE series (structural: part of
                                          # integrate.structure_key and of the generated source)

    @property
    def layout(self) -> Layout:
        return Layout(len(self.bearing_coord), len(self.mesh_labels), len(self.coordinate_labels),
                      *self.harmonics)

    @property
    def kind(self) -> str:
        """"full" or "reduced" (the same as `form`; kept for the callers that name it so)."""
        return self.form

    @property
    def n_coord(self) -> int:
        return len(self.coordinate_labels)

    @property
    def n_mesh(self) -> int:
        return len(self.mesh_labels)

    def structure(self) -> tuple:
        """Arguments every kernel takes, in order."""
        return (self.bearing_coord, self.bearing_idx, self.bearing_val, self.G_idx, self.G_val,
                self.B_idx, self.B_val, self.te_accel_coord, float(self.te_in_deformation))

    def get(self, name: str) -> np.ndarray:
        return self.column[self.layout.block(name)]

    def with_column(self, column: np.ndarray) -> "CompiledSystem":
        return replace(self, column=np.asarray(column, dtype=float))


def sparse_rows(dense: np.ndarray, min_width: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Padded sparse rows of a dense matrix: (indices, values), zero-padded."""
    width = max(min_width, max(int(np.count_nonzero(row)) for row in dense) if len(dense) else 1)
    idx = np.zeros((dense.shape[0], width), dtype=np.int64)
    val = np.zeros((dense.shape[0], width))
    for i, row in enumerate(dense):
        nz = np.flatnonzero(row)
        idx[i, : len(nz)] = nz
        val[i, : len(nz)] = row[nz]
    return idx, val


def stack_columns(systems: list[CompiledSystem]) -> np.ndarray:
    """Per-member parameter block (n_rows, n_members), C-contiguous."""
    return np.ascontiguousarray(np.stack([s.column for s in systems], axis=1))
