"""Engineering units: shaft speed (rpm), torque (N m) and backlash (um) to and from the
paper's dimensionless parameters, through the scaling a system carries.

The scaling (``geardyn.model.dimensionless``): ``omega = Omega / omega_n`` with the mesh
frequency ``Omega`` (rad/s), lengths in units of ``b_c`` and ``f_mg = T_g / (M_g
omega_n^2 b_c Rb_g)``. Conversions used here:

- speed: a gear with ``z`` teeth turning at ``n`` rpm meshes at ``Omega = 2 pi z n / 60``,
  so ``omega = n * (2 pi z / (60 omega_n))``. All meshes of a train share one mesh
  frequency (equal base-circle speeds along the rigid rotation), so a gear given without
  a tooth number gets the effective one ``z_g = Rb_g z_a / Rb_a`` of a toothed gear
  ``a`` of the same train (equal base pitch).
- backlash: ``b = B / b_c`` with ``B`` the *half* backlash of each mesh (the file's
  ``backlash``; the total circumferential play along the line of action is ``2 B``).
- torque: the torque of one gear (default: the input gear) in N m; every other gear's
  torque is scaled by the same factor, so the balance along the rigid rotation and the
  load shares are kept.

Every conversion is one multiplication by a factor of the system (``omega_per_rpm``,
``um_per_b``), so a speed given in rpm and its converted ``omega`` give bit-identical runs.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from geardyn.errors import GeardynInputError, require_finite

#: engineering quantities a sweep or map axis can be given in, and the parameter each sets
ENGINEERING_PARAMETERS = {"rpm": "omega", "backlash_um": "b"}
#: spellings accepted for them on the command line
ENGINEERING_ALIASES = {"rpm": "rpm", "backlash_um": "backlash_um", "backlash-um": "backlash_um"}
#: units of the engineering quantities
ENGINEERING_UNITS = {"rpm": "rpm", "backlash_um": "um", "torque": "N m"}


def _gear(system, gear: str | None, field: str = "gear"):
    """The named gear, or the (first) input gear when gear is None."""
    train = system.train
    if gear is None:
        inputs = [g for g in train.gears if g.role == "input"]
        return inputs[0] if inputs else train.gears[0]
    names = [g.name for g in train.gears]
    if str(gear) not in names:
        raise GeardynInputError(field, gear, f"no such gear in {system.name} (gears are {', '.join(names)})")
    return train.gear(str(gear))


def tooth_numbers(system) -> dict[str, float]:
    """Tooth number of every gear, effective where the file gives none.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.

    Returns
    -------
    dict of str to float
        Gear name -> tooth number. A gear with ``teeth`` keeps it; a gear without gets
        ``Rb_g z_a / Rb_a`` from the anchor gear ``a`` (the reference mesh's driving gear if
        toothed, else the first toothed gear). NaN for every gear if no gear has teeth.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import tooth_numbers
    >>> tooth_numbers(geardyn.load("locomotive"))["4"]
    21.0
    """
    train = system.train
    toothed = [g for g in train.gears if g.teeth]
    if not toothed:
        return {g.name: float("nan") for g in train.gears}
    ref = train.gear(train.mesh(train.reference_mesh).gear_a)
    anchor = ref if ref.teeth else toothed[0]
    per_radius = anchor.teeth / anchor.base_radius
    return {g.name: float(g.teeth) if g.teeth else g.base_radius * per_radius for g in train.gears}


def omega_per_rpm(system, gear: str | None = None) -> float:
    """Dimensionless mesh frequency per rpm of a gear: ``2 pi z / (60 omega_n)``.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    gear : str, optional
        Gear whose shaft speed is meant (default: the input gear).

    Returns
    -------
    float
        omega per rpm.

    Raises
    ------
    GeardynInputError
        Unknown gear, or no gear of the train has a tooth number.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import omega_per_rpm
    >>> round(1000 * omega_per_rpm(geardyn.load("locomotive")), 4)    # omega at 1000 rpm of gear 1
    1.3626
    """
    g = _gear(system, gear)
    z = tooth_numbers(system)[g.name]
    if not math.isfinite(z):
        raise GeardynInputError(f"gear {g.name}.teeth", None,
                                f"not given: no gear of {system.name} has `teeth` in its file, so a shaft speed "
                                "in rpm cannot be converted to the mesh frequency (give omega instead)")
    return 2.0 * math.pi * z / (60.0 * system.omega_n)


def _checked(value, field: str, *, positive: bool, rule: str) -> Any:
    """A finite number or array (as given) with a sign rule; the error names the first bad value."""
    values = np.asarray(value, dtype=float) if not np.isscalar(value) else require_finite(field, value)
    arr = np.atleast_1d(values)
    if not np.all(np.isfinite(arr)):
        raise GeardynInputError(field, value, "must be finite")
    bad = arr <= 0 if positive else arr < 0
    if np.any(bad):
        raise GeardynInputError(field, value if np.isscalar(value) else float(arr[bad][0]), rule)
    return values


def _speed(rpm, field: str) -> Any:
    return _checked(rpm, field, positive=True,
                    rule="must be > 0 (a shaft speed in rpm; the mesh frequency must be positive)")


def omega_from_rpm(system, rpm, gear: str | None = None, field: str = "rpm"):
    """Dimensionless mesh frequency for a shaft speed.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    rpm : float or array_like
        Shaft speed(s) of `gear`, rpm, > 0.
    gear : str, optional
        Gear whose speed is given (default: the input gear).
    field : str
        Name used in error messages.

    Returns
    -------
    float or ndarray
        ``omega = rpm * omega_per_rpm(system, gear)``.

    Raises
    ------
    GeardynInputError
        A speed that is not finite or not > 0, an unknown gear, no tooth numbers.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import omega_from_rpm, rpm_from_omega
    >>> s = geardyn.load("locomotive")
    >>> w = omega_from_rpm(s, 1500.0)
    >>> round(w, 5), round(rpm_from_omega(s, w), 9)
    (2.0439, 1500.0)
    """
    values = _speed(rpm, field)
    return values * omega_per_rpm(system, gear)


def rpm_from_omega(system, omega, gear: str | None = None):
    """Shaft speed of a gear (rpm) at a dimensionless mesh frequency.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    omega : float or array_like
        Dimensionless mesh frequency (frequencies).
    gear : str, optional
        Gear whose speed is returned (default: the input gear).

    Returns
    -------
    float or ndarray
        ``omega / omega_per_rpm(system, gear)``.

    Raises
    ------
    GeardynInputError
        Unknown gear, or no tooth numbers.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import rpm_from_omega
    >>> round(rpm_from_omega(geardyn.load("locomotive"), 1.0, gear="4"), 2)   # the fan gear, z = 21
    1712.41
    """
    return np.asarray(omega, dtype=float) / omega_per_rpm(system, gear) if not np.isscalar(omega) \
        else float(omega) / omega_per_rpm(system, gear)


def mesh_hz_per_1000rpm(system, gear: str | None = None) -> float:
    """Mesh (tooth-passing) frequency in Hz when `gear` turns at 1000 rpm: ``1000 z / 60``.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    gear : str, optional
        Gear (default: the input gear).

    Returns
    -------
    float
        Hz per 1000 rpm (NaN when no gear has a tooth number).

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import mesh_hz_per_1000rpm
    >>> round(mesh_hz_per_1000rpm(geardyn.load("locomotive")), 3)     # z1 = 49
    816.667
    """
    g = _gear(system, gear)
    return 1000.0 * tooth_numbers(system)[g.name] / 60.0


def um_per_b(system) -> float:
    """Micrometres of half backlash per unit of dimensionless backlash: ``b_c * 1e6``.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.

    Returns
    -------
    float
        um per unit b (the nominal length in um).

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import um_per_b
    >>> um_per_b(geardyn.load("locomotive"))          # b_c = 50 um
    50.0
    """
    return system.nominal_length * 1e6


def b_from_backlash_um(system, um, field: str = "backlash_um"):
    """Dimensionless backlash b for a half backlash in micrometres.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    um : float or array_like
        Half backlash B of the meshes, um, >= 0 (the total play is 2 B).
    field : str
        Name used in error messages.

    Returns
    -------
    float or ndarray
        ``b = um / um_per_b(system)``.

    Raises
    ------
    GeardynInputError
        A value that is not finite or is negative.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import b_from_backlash_um
    >>> b_from_backlash_um(geardyn.load("locomotive"), 25.0)
    0.5
    """
    values = _checked(um, field, positive=False, rule="must be >= 0 (half backlash in micrometres)")
    return values / um_per_b(system)


def backlash_um_from_b(system, b):
    """Half backlash in micrometres for a dimensionless backlash b.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    b : float or array_like
        Dimensionless backlash.

    Returns
    -------
    float or ndarray
        ``b * um_per_b(system)``.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import backlash_um_from_b
    >>> backlash_um_from_b(geardyn.load("locomotive"), 1.0)
    50.0
    """
    return np.asarray(b, dtype=float) * um_per_b(system) if not np.isscalar(b) else float(b) * um_per_b(system)


def torque_nm(system, gear: str | None = None) -> float:
    """Torque of a gear in N m, from the system's (possibly overridden) ``f_m``.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    gear : str, optional
        Gear (default: the input gear).

    Returns
    -------
    float
        ``T_g = f_mg M_g omega_n^2 b_c Rb_g`` (N m, positive as the file gives it).

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import torque_nm
    >>> round(torque_nm(geardyn.load("locomotive")), 9)
    800.0
    """
    g = _gear(system, gear)
    return system[f"f_m{g.name}"] * g.mass * system.omega_n**2 * system.nominal_length * g.base_radius


def torque_params(system, torque: float, gear: str | None = None, field: str = "torque") -> dict[str, float]:
    """The ``f_m`` parameters that put `torque` (N m) on `gear`, all others scaled alike.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    torque : float
        Torque of `gear`, N m, >= 0.
    gear : str, optional
        Gear (default: the input gear).
    field : str
        Name used in error messages.

    Returns
    -------
    dict of str to float
        ``{"f_m<g>": value}`` for every gear: the current values times ``torque / T_gear``,
        which keeps the torque balance and the load shares.

    Raises
    ------
    GeardynInputError
        A negative or non-finite torque, an unknown gear, or a gear that carries no torque
        now (there is nothing to scale).

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import torque_params
    >>> s = geardyn.load("locomotive")
    >>> p = torque_params(s, 400.0)
    >>> round(p["f_m2"] / s["f_m2"], 12)
    0.5
    """
    value = require_finite(field, torque)
    if value < 0:
        raise GeardynInputError(field, torque, "must be >= 0 (N m)")
    g = _gear(system, gear)
    now = system[f"f_m{g.name}"]
    if now == 0:
        raise GeardynInputError(field, torque, f"gear {g.name} carries no torque in {system.name}, so the load "
                                "cannot be scaled; name a loaded gear or set the torques in the file")
    ratio = value / torque_nm(system, g.name)
    return {f"f_m{x.name}": system[f"f_m{x.name}"] * ratio for x in system.train.gears}


def operating_point(system, *, rpm: float | None = None, gear: str | None = None, torque: float | None = None,
                    backlash_um: float | None = None, torque_gear: str | None = None):
    """The system at an operating point given in engineering units.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    rpm : float, optional
        Shaft speed of `gear` (rpm); sets ``omega``.
    gear : str, optional
        Gear whose speed `rpm` is (default: the input gear).
    torque : float, optional
        Torque of `torque_gear` in N m; every ``f_m`` is scaled by the same factor.
    backlash_um : float, optional
        Half backlash of every mesh, um; sets ``b``.
    torque_gear : str, optional
        Gear whose torque `torque` is (default: the input gear).

    Returns
    -------
    DimensionlessSystem
        A new system (the given one when nothing is set).

    Raises
    ------
    GeardynInputError
        Any bad value or gear name (see the conversions).

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import operating_point, rpm_from_omega
    >>> s = operating_point(geardyn.load("locomotive"), rpm=1200, torque=600, backlash_um=40)
    >>> round(rpm_from_omega(s, s["omega"]), 9), s["b"]
    (1200.0, 0.8)
    """
    values: dict[str, float] = {}
    if rpm is not None:
        values["omega"] = float(omega_from_rpm(system, rpm, gear))
    elif gear is not None:
        _gear(system, gear)
    if torque is not None:
        values.update(torque_params(system, torque, torque_gear))
    if backlash_um is not None:
        values["b"] = float(b_from_backlash_um(system, backlash_um))
    return system.with_params(**values) if values else system


def engineering_axis(system, name: str, values, gear: str | None = None, field: str | None = None):
    """(parameter, dimensionless values) for a sweep axis given in engineering units.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    name : str
        ``rpm`` or ``backlash_um`` (``backlash-um``); any other name is returned unchanged.
    values : array_like
        Axis values in rpm or um.
    gear : str, optional
        Gear of an rpm axis (default: the input gear).
    field : str, optional
        Name used in error messages.

    Returns
    -------
    (str, ndarray)
        The dimensionless parameter (``omega`` or ``b``) and its values.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import engineering_axis
    >>> engineering_axis(geardyn.load("locomotive"), "backlash_um", [0.0, 50.0])
    ('b', array([0., 1.]))
    """
    key = ENGINEERING_ALIASES.get(name)
    values = np.asarray(values, dtype=float)
    if key == "rpm":
        return "omega", np.asarray(omega_from_rpm(system, values, gear, field=field or "rpm"), dtype=float)
    if key == "backlash_um":
        return "b", np.asarray(b_from_backlash_um(system, values, field=field or "backlash_um"), dtype=float)
    return name, values


def is_engineering(name: str | None) -> bool:
    """True for an engineering axis name (``rpm``, ``backlash_um``, ``backlash-um``)."""
    return name in ENGINEERING_ALIASES


def unit_attrs(system, gear: str | None = None) -> dict[str, Any]:
    """Attributes recording the conversions of a result (stored on every CLI result).

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    gear : str, optional
        Gear whose speed the rpm factor is for (default: the input gear).

    Returns
    -------
    dict
        ``units_rpm_gear``, ``units_rpm_per_omega`` (NaN without tooth numbers),
        ``units_um_per_b``, ``units_mesh_hz_per_omega``.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import unit_attrs
    >>> unit_attrs(geardyn.load("locomotive"))["units_um_per_b"]
    50.0
    """
    g = _gear(system, gear)
    z = tooth_numbers(system)[g.name]
    return {"units_rpm_gear": g.name,
            "units_rpm_per_omega": 1.0 / omega_per_rpm(system, g.name) if math.isfinite(z) else float("nan"),
            "units_um_per_b": um_per_b(system),
            "units_mesh_hz_per_omega": system.omega_n / (2 * math.pi)}


#: keywords the Python verbs take for an operating point in engineering units
POINT_KEYWORDS = ("rpm", "gear", "torque", "torque_gear", "backlash_um")


class EngineeringPoint(NamedTuple):
    """What :func:`engineering_keywords` returns to a verb."""

    system: Any            #: the system with torque and backlash applied
    omega: float | None    #: omega as given, or converted from rpm
    keywords: dict         #: the verb's other keywords (dimensionless parameters, axes, options)
    gear: str | None       #: the gear of an rpm (speed or sweep axis), None for the input gear
    parameter: str | None  #: the swept parameter, ``rpm`` / ``backlash_um`` replaced by omega / b
    values: Any            #: its values, converted likewise

    @property
    def fixed(self) -> dict:
        """The keywords with omega among them: for verbs that take omega as a fixed parameter."""
        return self.keywords if self.omega is None else {**self.keywords, "omega": self.omega}


def engineering_keywords(system, keywords: dict, *, omega=None, parameter: str | None = None, values=None,
                         axes: bool = False) -> EngineeringPoint:
    """Take the engineering-unit keywords off a verb's keywords and apply them: the one
    way every Python verb accepts ``rpm=``, ``gear=``, ``torque=``, ``torque_gear=`` and
    ``backlash_um=`` (the CLI's ``--rpm``, ``--gear``, ``--torque``, ``--backlash-um``).

    Each quantity converts through the system's scaling by one multiplication
    (:func:`omega_from_rpm`, :func:`torque_params`, :func:`b_from_backlash_um`), so
    ``rpm=R`` gives the same run, bit for bit, as ``omega=omega_from_rpm(system, R)``.

    Parameters
    ----------
    system : DimensionlessSystem
        The gear train in dimensionless form.
    keywords : dict
        The verb's ``**overrides`` / ``**fixed`` / ``**axes``; the keywords of
        `POINT_KEYWORDS` are taken out, the others returned unchanged.
    omega : float, optional
        The verb's own ``omega`` argument (refused together with ``rpm``).
    parameter, values : str and array_like, optional
        A swept parameter and its values: ``rpm`` (of ``gear``) becomes ``omega`` and
        ``backlash_um`` becomes ``b``, the values converted.
    axes : bool
        ``parameter_map``: an array-valued ``rpm`` or ``backlash_um`` is a map axis (put back
        into the keywords as ``omega`` / ``b`` values); a scalar one fixes the operating point.

    Returns
    -------
    EngineeringPoint
        ``(system, omega, keywords, gear, parameter, values)``.

    Raises
    ------
    GeardynInputError
        ``rpm`` with ``omega`` (or with an omega axis or sweep), ``backlash_um`` with ``b``,
        ``torque`` with an ``f_m*``, a bad value or an unknown gear; named by the keyword.

    Examples
    --------
    >>> import geardyn
    >>> from geardyn.units import engineering_keywords, omega_from_rpm
    >>> s = geardyn.load("locomotive")
    >>> point = engineering_keywords(s, {"rpm": 1500.0, "backlash_um": 25.0, "k_a": 0.2})
    >>> point.omega == omega_from_rpm(s, 1500.0), point.system["b"], point.keywords
    (True, 0.5, {'k_a': 0.2})
    >>> engineering_keywords(s, {"gear": "4"}, parameter="rpm", values=[1000.0]).parameter
    'omega'
    """
    rest = dict(keywords)
    given = {k: rest.pop(k) for k in POINT_KEYWORDS if k in rest}
    rpm, gear, torque = given.get("rpm"), given.get("gear"), given.get("torque")
    torque_gear, backlash_um = given.get("torque_gear"), given.get("backlash_um")
    if gear is not None:
        gear = str(_gear(system, gear).name)
    if torque_gear is not None:
        torque_gear = str(_gear(system, torque_gear, "torque_gear").name)
    if axes:             # parameter_map: an array-valued rpm / backlash_um is an axis, kept in its place
        rebuilt = {}
        for name, value in keywords.items():
            if name in ("rpm", "backlash_um") and np.ndim(value) > 0:
                target, converted = engineering_axis(system, name, value, gear, field=name)
                if target in keywords:
                    raise GeardynInputError(name, "an axis", f"conflicts with {target} given too: give the axis "
                                            f"once, as {name} or as {target}")
                rebuilt[target] = converted
                rpm, backlash_um = (None, backlash_um) if name == "rpm" else (rpm, None)
            elif name not in POINT_KEYWORDS:
                rebuilt[name] = value
        rest = rebuilt
    for name, value in (("rpm", rpm), ("torque", torque), ("backlash_um", backlash_um)):
        if value is not None and np.ndim(value) > 0:
            raise GeardynInputError(name, value, "must be one number (sweep it as the parameter "
                                    f"{name!r} of bifurcation or as a map axis)" if name != "torque"
                                    else "must be one number (N m)")
    if rpm is not None and omega is not None:
        raise GeardynInputError("rpm", rpm, f"conflicts with omega ({omega}): give the speed once, in rpm or as omega")
    swept = parameter
    if parameter is not None and is_engineering(parameter):
        parameter, values = engineering_axis(system, parameter, values, gear,
                                             field=ENGINEERING_ALIASES[parameter])
    # each engineering keyword against everything else that sets the same coefficients
    others = [(name, name) for name in rest]
    if parameter is not None:
        others.insert(0, (f"the swept parameter {swept!r}" if swept != parameter else "the swept parameter",
                          parameter))
    mine = [("rpm", rpm, ["omega"]), ("backlash_um", backlash_um, ["b"]),
            ("torque", torque, [f"f_m{g.name}" for g in system.train.gears])]
    for name, value, sets in mine:
        if value is None:
            continue
        covered = set().union(*(system.coefficients_of(n) for n in sets))
        for label, other in others:
            if system.coefficients_of(other) & covered:
                shown = label if label == other else f"{label} ({other})"
                raise GeardynInputError(name, value, f"conflicts with {shown} given too: both set "
                                        f"{other if other in sets else ', '.join(sorted(covered & system.coefficients_of(other)))}"
                                        "; give it once")
    if rpm is not None:
        omega = float(omega_from_rpm(system, rpm, gear))
    system = operating_point(system, torque=torque, backlash_um=backlash_um, torque_gear=torque_gear)
    return EngineeringPoint(system, omega, rest, gear, parameter, values)
