"""Physical elements of a gear train, in SI units, validated on construction.

Conventions (MODEL_NOTES.md section 1):
- every gear has an in-plane position (X, Y) held by a bearing and a rotation
  angle theta, measured positive in that gear's own sense of rotation;
- the dead-zone clearance function f(x, B) = x - B (x > B), 0 (|x| <= B), x + B (x < -B);
- a mesh deformation along the line of action is
      delta = nx (Xa - Xb) + ny (Ya - Yb) + r (Rb_a theta_a - Rb_b theta_b) - e(t),
  with transmission error e(t) = E cos(Omega t + psi) (or a Fourier series in the mesh
  angle Omega t + psi: see geardyn/model/excitation.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from geardyn.errors import (
    GeardynInputError,
    require_finite,
    require_nonnegative,
    require_positive,
)


@dataclass(frozen=True)
class Bearing:
    """Linear spring-damper support with a radial clearance, per axis (SI units).

    Parameters
    ----------
    stiffness_x, stiffness_y : float
        N/m.
    damping_x, damping_y : float
        N s/m (viscous, acts on the full velocity).
    clearance : float
        m, half of the radial clearance (B_i of Eq. 2).
    rigid : bool
        The gear centre does not move (no X, Y coordinates).
    name : str
        Label in messages.

    Raises
    ------
    GeardynInputError
        For a non-positive stiffness (unless rigid), a negative damping or clearance.

    Examples
    --------
    >>> Bearing(stiffness_x=1e8, stiffness_y=1e8, clearance=1e-5).clearance
    1e-05
    >>> Bearing(stiffness_x=-1.0)
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: bearing.stiffness_x = -1.0: must be > 0
    """

    stiffness_x: float = 0.0
    stiffness_y: float = 0.0
    damping_x: float = 0.0
    damping_y: float = 0.0
    clearance: float = 0.0
    rigid: bool = False
    name: str = "bearing"

    def __post_init__(self):
        if not isinstance(self.rigid, bool):
            raise GeardynInputError(f"{self.name}.rigid", self.rigid, "must be True or False")
        if self.rigid:
            return
        for attr in ("stiffness_x", "stiffness_y"):
            object.__setattr__(self, attr, require_positive(f"{self.name}.{attr}", getattr(self, attr)))
        for attr in ("damping_x", "damping_y", "clearance"):
            object.__setattr__(self, attr, require_nonnegative(f"{self.name}.{attr}", getattr(self, attr)))

    @classmethod
    def with_damping_ratio(cls, stiffness: float, damping_ratio: float, mass: float,
                           clearance: float = 0.0, name: str = "bearing") -> "Bearing":
        """Isotropic bearing whose damping is given as a ratio zeta: C = 2 zeta sqrt(K M)."""
        k = require_positive(f"{name}.stiffness", stiffness)
        zeta = require_nonnegative(f"{name}.damping_ratio", damping_ratio)
        m = require_positive(f"{name}.mass", mass)
        c = 2.0 * zeta * math.sqrt(k * m)
        return cls(k, k, c, c, clearance, name=name)


@dataclass(frozen=True)
class Gear:
    """A gear body (SI units).

    Parameters
    ----------
    name : str
        Unique name in the train.
    mass : float
        kg.
    inertia : float
        kg m^2, polar moment of inertia about the shaft.
    base_radius : float
        m (Rb).
    torque : float
        N m, applied in the gear's own sense of rotation (an input drives with a positive
        torque; a load torque resisting the motion is also given as a positive number and
        enters with the sign set by `role`).
    role : {"input", "output"}
        Torque +T (input) or -T (output).
    bearing : Bearing
        Its support.
    teeth : int, optional
        Tooth number (gives shaft speeds in rpm).

    Raises
    ------
    GeardynInputError
        For a non-positive mass, inertia or base radius, a negative torque, an unknown
        role, a bearing that is not a Bearing or a tooth number that is not positive.

    Examples
    --------
    >>> g = Gear("1", mass=2.0, inertia=1e-3, base_radius=0.05, torque=10.0, role="input")
    >>> g.signed_torque
    10.0
    """

    name: str
    mass: float
    inertia: float
    base_radius: float
    torque: float = 0.0
    role: str = "output"
    bearing: Bearing = field(default_factory=lambda: Bearing(rigid=True))
    teeth: int | None = None      # tooth number, for engineering units (rpm from mesh frequency)

    def __post_init__(self):
        if self.teeth is not None and (not float(self.teeth).is_integer() or self.teeth < 1):
            raise GeardynInputError(f"gear {self.name}.teeth", self.teeth, "must be a positive integer")
        if not isinstance(self.name, str) or not self.name:
            raise GeardynInputError("gear.name", self.name, "must be a non-empty string")
        label = f"gear {self.name}"
        object.__setattr__(self, "mass", require_positive(f"{label}.mass", self.mass))
        object.__setattr__(self, "inertia", require_positive(f"{label}.inertia", self.inertia))
        object.__setattr__(self, "base_radius", require_positive(f"{label}.base_radius", self.base_radius))
        object.__setattr__(self, "torque", require_nonnegative(f"{label}.torque", self.torque))
        if self.role not in ("input", "output"):
            raise GeardynInputError(f"{label}.role", self.role, "must be 'input' or 'output'")
        if not isinstance(self.bearing, Bearing):
            raise GeardynInputError(f"{label}.bearing", self.bearing, "must be a Bearing")

    @property
    def signed_torque(self) -> float:
        """Generalised torque on theta (N m): +T for the input, -T for a load."""
        return self.torque if self.role == "input" else -self.torque


@dataclass(frozen=True)
class Mesh:
    """A spur-gear mesh between gear_a (driving side) and gear_b (SI units).

    Parameters
    ----------
    name : str
        Mesh label (its digits label the results' ``pair`` dimension).
    gear_a, gear_b : str
        Names of the two gears.
    mean_stiffness : float
        N/m, Km.
    stiffness_variation : float
        Relative amplitude Ka of K(t) = Km (1 + Ka cos(Omega t + psi)).
    damping_ratio : float
        C = 2 damping_ratio sqrt(Km M_ab) (paper: C_mj).
    backlash : float
        m, half of the total backlash (B of Eq. 8).
    te_amplitude : float
        m, amplitude E of the transmission error.
    phase : float
        rad, psi of stiffness and transmission error.
    projection : tuple of float
        (nx, ny, r) of the deformation (see the module docstring).
    key : str, optional
        Short label; the train falls back to the name when keys clash.
    stiffness_phase, te_phase : float
        rad, phase of the first harmonic (default 0).
    stiffness_harmonics : tuple of (float, float)
        ((Ka_h, phi_h), ...) for h = 2, 3, ... (relative, rad).
    te_harmonics : tuple of (float, float)
        ((E_h, phi_h), ...) for h = 2, 3, ... (m, rad).
    stiffness_source, te_source : str
        Where a series came from (shown by `geardyn info`).

    Higher harmonics (all optional; theta = Omega t + psi is the mesh angle)::

        K(t) = Km (1 + Ka cos(theta + stiffness_phase) + sum_h Ka_h cos(h theta + phi_h))
        e(t) = E cos(theta + te_phase) + sum_h E_h cos(h theta + phi_h)

    Raises
    ------
    GeardynInputError
        For a non-positive stiffness, a variation outside [0, 1), a negative damping ratio,
        backlash or transmission error, a non-finite phase, a malformed projection,
        equal gears, or harmonics that are malformed or let the stiffness reach zero.

    Examples
    --------
    >>> m = Mesh("12", "1", "2", mean_stiffness=1e8, stiffness_variation=0.2, backlash=1e-4)
    >>> m.mean_stiffness, m.backlash
    (100000000.0, 0.0001)
    """

    name: str
    gear_a: str
    gear_b: str
    mean_stiffness: float
    stiffness_variation: float = 0.0
    damping_ratio: float = 0.0
    backlash: float = 0.0
    te_amplitude: float = 0.0
    phase: float = 0.0
    projection: tuple[float, float, float] = (0.0, 1.0, 1.0)
    key: str | None = None
    stiffness_phase: float = 0.0
    stiffness_harmonics: tuple = ()
    te_phase: float = 0.0
    te_harmonics: tuple = ()
    stiffness_source: str = ""
    te_source: str = ""

    def __post_init__(self):
        for attr in ("name", "gear_a", "gear_b") + (("key",) if self.key is not None else ()):
            if not isinstance(getattr(self, attr), str) or not getattr(self, attr):
                raise GeardynInputError(f"mesh {self.name}.{attr}", getattr(self, attr), "must be a non-empty string")
        label = f"mesh {self.name}"
        if self.gear_a == self.gear_b:
            raise GeardynInputError(f"{label}.gears", (self.gear_a, self.gear_b), "a mesh needs two different gears")
        object.__setattr__(self, "mean_stiffness", require_positive(f"{label}.mean_stiffness", self.mean_stiffness))
        variation = require_nonnegative(f"{label}.stiffness_variation", self.stiffness_variation)
        if variation >= 1.0:
            raise GeardynInputError(f"{label}.stiffness_variation", variation, "must be < 1 (stiffness must stay positive)")
        object.__setattr__(self, "stiffness_variation", variation)
        object.__setattr__(self, "damping_ratio", require_nonnegative(f"{label}.damping_ratio", self.damping_ratio))
        object.__setattr__(self, "backlash", require_nonnegative(f"{label}.backlash", self.backlash))
        object.__setattr__(self, "te_amplitude", require_nonnegative(f"{label}.te_amplitude", self.te_amplitude))
        object.__setattr__(self, "phase", require_finite(f"{label}.phase", self.phase))
        if len(self.projection) != 3:
            raise GeardynInputError(f"{label}.projection", self.projection, "must be [nx, ny, r]")
        nx, ny, r = (require_finite(f"{label}.projection", v) for v in self.projection)
        if abs(r) == 0.0:
            raise GeardynInputError(f"{label}.projection", self.projection, "the rotational factor r must be non-zero")
        object.__setattr__(self, "projection", (nx, ny, r))
        if self.key is None:
            object.__setattr__(self, "key", self.gear_b)
        from geardyn.model.excitation import check_series, stiffness_minimum

        for attr in ("stiffness_phase", "te_phase"):
            object.__setattr__(self, attr, require_finite(f"{label}.{attr}", getattr(self, attr)))
        for attr in ("stiffness_harmonics", "te_harmonics"):
            object.__setattr__(self, attr, check_series(f"{label}.{attr}", getattr(self, attr)))
        for attr in ("stiffness_source", "te_source"):
            if not isinstance(getattr(self, attr), str):
                raise GeardynInputError(f"{label}.{attr}", getattr(self, attr), "must be a string")
        lowest = stiffness_minimum(self.stiffness_series)
        if lowest <= 0:
            raise GeardynInputError(f"{label}.stiffness_harmonics", self.stiffness_series,
                                    f"the stiffness K(t)/Km falls to {lowest:.6g} (must stay > 0)")

    @property
    def stiffness_series(self) -> tuple:
        """((Ka_1, phi_1), (Ka_2, phi_2), ...): the whole relative stiffness series."""
        return ((self.stiffness_variation, self.stiffness_phase),) + tuple(self.stiffness_harmonics)

    @property
    def te_series(self) -> tuple:
        """((E_1, phi_1), (E_2, phi_2), ...) in m: the whole transmission-error series."""
        return ((self.te_amplitude, self.te_phase),) + tuple(self.te_harmonics)

    @property
    def n_stiffness_harmonics(self) -> int:
        """Harmonics the generated equations need: 1 for the classic model, else >= 2.

        A first harmonic with its own phase needs the general form (its sine term), which
        starts at two harmonics (the second with amplitude 0)."""
        n = 1 + len(self.stiffness_harmonics)
        return max(n, 2) if self.stiffness_phase != 0.0 else n

    @property
    def n_te_harmonics(self) -> int:
        """As n_stiffness_harmonics, for the transmission error."""
        n = 1 + len(self.te_harmonics)
        return max(n, 2) if self.te_phase != 0.0 else n

    @classmethod
    def from_geometry(cls, name: str, gear_a: str, gear_b: str, *, pressure_angle: float,
                      line_of_centres: float, gear_a_rotation: str = "ccw", **kwargs) -> "Mesh":
        """Mesh from its layout: angles in radians, line of centres from gear_a to gear_b.

        The line of action is the common base-circle tangent on which gear_a, turning
        in `gear_a_rotation` ("ccw" or "cw"), pushes gear_b: its unit vector is the
        line of centres turned by +-(90 deg - pressure angle). Rotations are measured in
        each gear's own sense, so the rotational factor is r = 1.
        """
        if gear_a_rotation not in ("ccw", "cw"):
            raise GeardynInputError(f"mesh {name}.gear_a_rotation", gear_a_rotation, "must be 'ccw' or 'cw'")
        alpha = require_finite(f"mesh {name}.pressure_angle", pressure_angle)
        if not 0.0 < alpha < math.pi / 2:
            raise GeardynInputError(f"mesh {name}.pressure_angle_deg", round(math.degrees(alpha), 6),
                                    "must be between 0 and 90 degrees")
        phi = require_finite(f"mesh {name}.line_of_centres", line_of_centres)
        sense = 1.0 if gear_a_rotation == "ccw" else -1.0
        # In the frame of the line of centres the force on gear_b is (sin a, sense cos a).
        local_x, local_y = math.sin(alpha), sense * math.cos(alpha)
        nx = local_x * math.cos(phi) - local_y * math.sin(phi)
        ny = local_x * math.sin(phi) + local_y * math.cos(phi)
        return cls(name, gear_a, gear_b, projection=(nx, ny, 1.0), **kwargs)
