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
    """Linear spring-damper support with a radial clearance, per axis.

    stiffness_x, stiffness_y : N/m
    damping_x, damping_y     : N s/m (viscous, acts on the full velocity)
    clearance                : m, half of the radial clearance (B_i of Eq. 2)
    rigid                    : the gear centre does not move (no X, Y coordinates)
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
    """A gear body.

    mass        : kg
    inertia     : kg m^2 (polar moment of inertia about the shaft)
    base_radius : m (Rb)
    torque      : N m, applied in the gear's own sense of rotation (input > 0 drives,
                  a load torque resisting the motion is given as a positive number and
                  enters with the sign set by `role`)
    role        : "input" (torque +T) or "output" (torque -T)
    teeth       : tooth number (optional; gives shaft speeds in rpm)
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
    """A spur-gear mesh between gear_a (driving side) and gear_b.

    mean_stiffness     : N/m, Km
    stiffness_variation: relative amplitude Ka of K(t) = Km (1 + Ka cos(Omega t + psi))
    damping_ratio      : C = 2 damping_ratio sqrt(Km M_ab)  (paper: C_mj)
    backlash           : m, half of the total backlash (B of Eq. 8)
    te_amplitude       : m, amplitude E of the transmission error
    phase              : rad, psi of stiffness and transmission error
    projection         : (nx, ny, r) of the deformation (see module docstring)

    Higher harmonics (all optional; theta = Omega t + psi is the mesh angle):

        K(t) = Km (1 + Ka cos(theta + stiffness_phase) + sum_h Ka_h cos(h theta + phi_h))
        e(t) = E cos(theta + te_phase) + sum_h E_h cos(h theta + phi_h)

    stiffness_phase, te_phase : rad, phase of the first harmonic (default 0)
    stiffness_harmonics       : ((Ka_h, phi_h), ...) for h = 2, 3, ... (relative, rad)
    te_harmonics              : ((E_h, phi_h), ...) for h = 2, 3, ... (m, rad)
    stiffness_source, te_source : where a series came from (shown by `geardyn info`)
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
