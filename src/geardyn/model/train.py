"""GearTrain: gears + meshes composed into one mechanical system.

All generalised forces come from the kinematics by virtual work
(MODEL_NOTES.md section 1): each mesh deformation is a linear form in the
coordinates, delta_j = G_j . q - e_j(t), and its force F_j acts on coordinate k with
Q_k = -F_j dDelta_j/dq_k = -F_j G_jk. No equation of motion is written by hand.
"""

from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass, field

import numpy as np

from geardyn.errors import GeardynInputError
from geardyn.model.elements import Gear, Mesh

#: relative torque imbalance accepted as round-off (|sum| / largest term)
TORQUE_BALANCE_TOLERANCE = 1e-6


def dead_zone(x, gap):
    """f(x, b) of Eqs. 2, 8: zero inside the clearance, linear outside."""
    return x - np.clip(x, -gap, gap)


@dataclass(frozen=True)
class Coordinate:
    gear: str
    kind: str  # "x", "y" or "theta"

    @property
    def label(self) -> str:
        return {"x": "X", "y": "Y", "theta": "theta"}[self.kind] + self.gear


@dataclass(frozen=True)
class GearTrain:
    """A train of gears on bearings, coupled by meshes (SI units).

    Parameters
    ----------
    gears : sequence of Gear
        At least two, with unique names.
    meshes : sequence of Mesh
        At least one; each names two gears of the train.
    nominal_length : float
        m, b_c of the paper's scaling.
    reference_mesh : str, optional
        Name of the mesh whose Km and equivalent mass define omega_n (default the first).
    name, description : str
        Labels.
    assumptions : tuple of str
        Assumptions made where the source gives no value (reported by ``geardyn info``).

    Raises
    ------
    GeardynInputError
        For duplicate gear or mesh names, a mesh naming an unknown gear, an unknown
        reference mesh, no input gear or a non-positive nominal length.

    Examples
    --------
    >>> import geardyn
    >>> train = geardyn.load("single-pair").train
    >>> [g.name for g in train.gears], [m.name for m in train.meshes]
    (['1', '2'], ['12'])
    >>> GearTrain(train.gears, train.meshes, nominal_length=-1.0)
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: nominal_length = -1.0: must be > 0
    """

    gears: tuple[Gear, ...]
    meshes: tuple[Mesh, ...]
    nominal_length: float
    reference_mesh: str | None = None
    name: str = "gear train"
    description: str = ""
    assumptions: tuple[str, ...] = field(default=())

    def __post_init__(self):
        from geardyn.errors import require_positive

        object.__setattr__(self, "nominal_length", require_positive("nominal_length", self.nominal_length))
        object.__setattr__(self, "gears", tuple(self.gears))
        object.__setattr__(self, "meshes", tuple(self.meshes))
        if not self.gears:
            raise GeardynInputError("gears", [], "a gear train needs at least two gears")
        if not self.meshes:
            raise GeardynInputError("meshes", [], "a gear train needs at least one mesh")
        names = [g.name for g in self.gears]
        for name in names:
            if names.count(name) > 1:
                raise GeardynInputError("gear.name", name, "gear names must be unique")
        mesh_names = [m.name for m in self.meshes]
        for name in mesh_names:
            if mesh_names.count(name) > 1:
                raise GeardynInputError("mesh.name", name, "mesh names must be unique")
        keys = [m.key for m in self.meshes]
        for mesh in self.meshes:
            for end in ("gear_a", "gear_b"):
                gear = getattr(mesh, end)
                if gear not in names:
                    raise GeardynInputError(f"mesh {mesh.name}.{end}", gear,
                                            f"no such gear (gears are {', '.join(names)})")
        # clashing keys fall back to the mesh names, on copies: the caller's frozen Mesh is not rewritten
        object.__setattr__(self, "meshes", tuple(dataclasses.replace(m, key=m.name) if keys.count(m.key) > 1 else m
                                                 for m in self.meshes))
        if self.reference_mesh is None:
            object.__setattr__(self, "reference_mesh", self.meshes[0].name)
        elif self.reference_mesh not in mesh_names:
            raise GeardynInputError("reference_mesh", self.reference_mesh,
                                    f"no such mesh (meshes are {', '.join(mesh_names)})")
        self._check_connected()
        self._check_torque_balance()

    # ------------------------------------------------------------------ structure
    def gear(self, name: str) -> Gear:
        """The gear called `name`.

        Parameters
        ----------
        name : str
            A gear name of the train.

        Returns
        -------
        Gear

        Raises
        ------
        GeardynInputError
            For a name that is not one of the train's gears.

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("single-pair").train.gear("1").role
        'input'
        """
        for g in self.gears:
            if g.name == name:
                return g
        raise GeardynInputError("gear", name, f"no such gear (gears are {', '.join(g.name for g in self.gears)})")

    def mesh(self, name: str) -> Mesh:
        """The mesh called `name`.

        Parameters
        ----------
        name : str
            A mesh name of the train.

        Returns
        -------
        Mesh

        Raises
        ------
        GeardynInputError
            For a name that is not one of the train's meshes.

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("single-pair").train.mesh("12").gear_b
        '2'
        """
        for m in self.meshes:
            if m.name == name:
                return m
        raise GeardynInputError("mesh", name, f"no such mesh (meshes are {', '.join(m.name for m in self.meshes)})")

    @property
    def coordinates(self) -> tuple[Coordinate, ...]:
        coords = []
        for gear in self.gears:
            if not gear.bearing.rigid:
                coords += [Coordinate(gear.name, "x"), Coordinate(gear.name, "y")]
            coords.append(Coordinate(gear.name, "theta"))
        return tuple(coords)

    @property
    def harmonics(self) -> tuple[int, int]:
        """(stiffness, TE) harmonics of the excitation series: the largest over the meshes."""
        return (max(m.n_stiffness_harmonics for m in self.meshes), max(m.n_te_harmonics for m in self.meshes))

    def coordinate_index(self, gear: str, kind: str) -> int | None:
        """Index of the coordinate of `gear` of `kind` ("x", "y" or "theta") in
        :attr:`coordinates`, or None when the gear has no such coordinate (rigid bearing).

        Examples
        --------
        >>> import geardyn
        >>> geardyn.load("single-pair").train.coordinate_index("2", "x") is None
        True
        """
        for i, c in enumerate(self.coordinates):
            if c.gear == gear and c.kind == kind:
                return i
        return None

    def _check_connected(self):
        names = [g.name for g in self.gears]
        reached = {names[0]}
        changed = True
        while changed:
            changed = False
            for m in self.meshes:
                if (m.gear_a in reached) != (m.gear_b in reached):
                    reached |= {m.gear_a, m.gear_b}
                    changed = True
        missing = [n for n in names if n not in reached]
        if missing:
            raise GeardynInputError("meshes", [m.name for m in self.meshes],
                                    f"every gear must be meshed into the train; not connected: {', '.join(missing)}")

    # --------------------------------------------------------------- mass, torques
    def equivalent_mass(self, mesh: Mesh) -> float:
        """M_ab = I_a I_b / (I_a Rb_b^2 + I_b Rb_a^2), kg (text after Eq. 8)."""
        a, b = self.gear(mesh.gear_a), self.gear(mesh.gear_b)
        return a.inertia * b.inertia / (a.inertia * b.base_radius**2 + b.inertia * a.base_radius**2)

    def mesh_damping(self, mesh: Mesh) -> float:
        """C = 2 C_m sqrt(Km M_ab), N s/m."""
        return 2.0 * mesh.damping_ratio * math.sqrt(mesh.mean_stiffness * self.equivalent_mass(mesh))

    def mass_vector(self) -> np.ndarray:
        """Generalised masses: M for X, Y (kg); I for theta (kg m^2)."""
        return np.array([self.gear(c.gear).inertia if c.kind == "theta" else self.gear(c.gear).mass
                         for c in self.coordinates])

    def torque_vector(self) -> np.ndarray:
        """Generalised forces of the applied torques (N m on theta coordinates)."""
        return np.array([self.gear(c.gear).signed_torque if c.kind == "theta" else 0.0
                         for c in self.coordinates])

    def projection_matrix(self) -> np.ndarray:
        """G with delta_j = G_j . q - e_j (q in m and rad). Shape (n_mesh, n_coord)."""
        G = np.zeros((len(self.meshes), len(self.coordinates)))
        for j, mesh in enumerate(self.meshes):
            nx, ny, r = mesh.projection
            for gear_name, sign in ((mesh.gear_a, 1.0), (mesh.gear_b, -1.0)):
                gear = self.gear(gear_name)
                for kind, coef in (("x", nx), ("y", ny), ("theta", r * gear.base_radius)):
                    k = self.coordinate_index(gear_name, kind)
                    if k is not None:
                        G[j, k] += sign * coef
        return G

    def rigid_rotation(self) -> np.ndarray:
        """The mode that leaves every mesh undeformed: theta_i = phi / Rb_i."""
        mode = np.zeros(len(self.coordinates))
        for k, c in enumerate(self.coordinates):
            if c.kind == "theta":
                mode[k] = 1.0 / self.gear(c.gear).base_radius
        return mode

    def torque_imbalance(self) -> float:
        """Work of the torques along the rigid rotation, N: T1/Rb1 - T2/Rb2 - ... ."""
        return float(self.torque_vector() @ self.rigid_rotation())

    def _check_torque_balance(self):
        terms = self.torque_vector() * self.rigid_rotation()
        scale = max(np.abs(terms).max(), 1e-300)
        imbalance = terms.sum()
        if abs(imbalance) > TORQUE_BALANCE_TOLERANCE * scale and np.abs(terms).max() > 0:
            parts = " ".join(f"{'+' if t >= 0 else '-'} {abs(t):.6g}" for t in terms if t != 0)
            raise GeardynInputError(
                "torques", {g.name: g.signed_torque for g in self.gears},
                f"unbalanced: sum of T_i/Rb_i along the rigid rotation = {parts} = {imbalance:.6g} N "
                f"(must be 0; an unbalanced set accelerates the whole train)")

    # ------------------------------------------------------------------ statics
    def static_mesh_forces(self) -> np.ndarray:
        """Mean mesh forces (N) that hold every gear in rotational equilibrium.

        Rotational equilibrium sum_j F_j G_jk = T_k on theta coordinates; unique for a
        tree of meshes, solved in least squares otherwise.
        """
        G = self.projection_matrix()
        rot = [k for k, c in enumerate(self.coordinates) if c.kind == "theta"]
        forces, *_ = np.linalg.lstsq(G[:, rot].T, self.torque_vector()[rot], rcond=None)
        return forces

    # ------------------------------------------------------- SI equations of motion
    def si_arrays(self) -> dict:
        """Plain arrays for the SI equations of motion (used by reference integrators)."""
        coords = self.coordinates
        k_b = np.zeros(len(coords))
        c_b = np.zeros(len(coords))
        gap_b = np.zeros(len(coords))
        for k, c in enumerate(coords):
            if c.kind in ("x", "y"):
                bearing = self.gear(c.gear).bearing
                k_b[k] = bearing.stiffness_x if c.kind == "x" else bearing.stiffness_y
                c_b[k] = bearing.damping_x if c.kind == "x" else bearing.damping_y
                gap_b[k] = bearing.clearance
        return dict(
            mass=self.mass_vector(), torque=self.torque_vector(), G=self.projection_matrix(),
            bearing_stiffness=k_b, bearing_damping=c_b, bearing_gap=gap_b,
            mesh_stiffness=np.array([m.mean_stiffness for m in self.meshes]),
            mesh_variation=np.array([m.stiffness_variation for m in self.meshes]),
            mesh_damping=np.array([self.mesh_damping(m) for m in self.meshes]),
            mesh_gap=np.array([m.backlash for m in self.meshes]),
            te_amplitude=np.array([m.te_amplitude for m in self.meshes]),
            phase=np.array([m.phase for m in self.meshes]),
            stiffness_series=[np.array(m.stiffness_series) for m in self.meshes],
            te_series=[np.array(m.te_series) for m in self.meshes],
        )

    def acceleration_si(self, t: float, q: np.ndarray, qdot: np.ndarray, mesh_frequency: float,
                        arrays: dict | None = None) -> np.ndarray:
        """q'' in SI units (m/s^2, rad/s^2) at time t (s) for mesh frequency Omega (rad/s).

        Written straight from Eqs. 1-8 with virtual-work forces; independent of the
        dimensionless kernels, so it serves as their reference.
        """
        a = arrays or self.si_arrays()
        angle = mesh_frequency * t + a["phase"]
        te = np.zeros(len(angle))
        te_rate = np.zeros(len(angle))
        factor = np.ones(len(angle))
        for j, theta in enumerate(angle):
            for h, (amplitude, phi) in enumerate(a["te_series"][j], start=1):
                te[j] += amplitude * np.cos(h * theta + phi)
                te_rate[j] -= amplitude * h * mesh_frequency * np.sin(h * theta + phi)
            for h, (amplitude, phi) in enumerate(a["stiffness_series"][j], start=1):
                factor[j] += amplitude * np.cos(h * theta + phi)
        deformation = a["G"] @ q - te
        deformation_rate = a["G"] @ qdot - te_rate
        stiffness = a["mesh_stiffness"] * factor
        mesh_force = stiffness * dead_zone(deformation, a["mesh_gap"]) + a["mesh_damping"] * deformation_rate
        bearing_force = a["bearing_stiffness"] * dead_zone(q, a["bearing_gap"]) + a["bearing_damping"] * qdot
        return (a["torque"] - a["G"].T @ mesh_force - bearing_force) / a["mass"]
