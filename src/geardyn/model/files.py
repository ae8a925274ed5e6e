"""Gear-train files (TOML): read, validate, resolve presets.

See docs/file-format.md. Every key is checked; an unknown key or a wrong type is a
GeardynInputError naming the key and what is allowed.
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from geardyn.errors import GeardynInputError, require_finite, require_positive
from geardyn.model.dimensionless import DimensionlessSystem
from geardyn.model.elements import Bearing, Gear, Mesh
from geardyn.model.train import GearTrain

PRESETS = ("locomotive", "single-pair", "locomotive-paper")

TOP_KEYS = {"name", "description", "nominal_length", "reference_mesh", "geometry", "assumptions",
            "gears", "meshes", "dimensionless", "variant"}
GEOMETRY_KEYS = {"module", "pressure_angle_deg", "density", "face_width"}
GEAR_KEYS = {"name", "mass", "inertia", "base_radius", "teeth", "face_width", "torque", "load_share",
             "role", "bearing"}
BEARING_KEYS = {"stiffness", "stiffness_x", "stiffness_y", "damping", "damping_x", "damping_y",
                "damping_ratio", "clearance", "rigid"}
MESH_KEYS = {"name", "gears", "mean_stiffness", "stiffness_variation", "damping_ratio", "backlash",
             "te_amplitude", "phase", "phase_deg", "projection", "geometry", "key",
             "stiffness_phase_deg", "stiffness_harmonics", "te_phase_deg", "te_harmonics",
             "contact_ratio_stiffness", "measured_te"}
CONTACT_RATIO_KEYS = {"contact_ratio", "harmonics", "pair_ratio", "smoothing"}
MEASURED_TE_KEYS = {"file", "harmonics", "angle_unit", "error_unit", "gear"}
MESH_GEOMETRY_KEYS = {"line_of_centres_deg", "gear_a_rotation", "pressure_angle_deg"}


def _check_keys(table: dict, allowed: set[str], where: str):
    if not isinstance(table, dict):
        raise GeardynInputError(where, table, "must be a table")
    for key in table:
        if key not in allowed:
            raise GeardynInputError(f"{where}.{key}", table[key],
                                    f"unknown key; allowed: {', '.join(sorted(allowed))}")


def _number(table: dict, key: str, where: str, default=None, positive=False) -> float:
    if key not in table:
        if default is None:
            raise GeardynInputError(f"{where}.{key}", None, "is required")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise GeardynInputError(f"{where}.{key}", value, "must be a number")
    return require_positive(f"{where}.{key}", value) if positive else require_finite(f"{where}.{key}", value)


def _text(table: dict, key: str, where: str, default: str | None = None, choices=None) -> str | None:
    """A TOML string, strictly: a number, boolean, list or table is refused (never str()-ed)."""
    if key not in table:
        return default
    value = table[key]
    if not isinstance(value, str):
        raise GeardynInputError(f"{where}.{key}" if where else key, value,
                                f"must be a string (in quotes){'' if not choices else ': ' + ' or '.join(choices)}")
    if choices is not None and value not in choices:
        raise GeardynInputError(f"{where}.{key}" if where else key, value, f"must be {' or '.join(map(repr, choices))}")
    return value


def _flag(table: dict, key: str, where: str, default: bool = False) -> bool:
    """A TOML boolean, strictly: "false", "yes", 0 or 1 are refused (a string "false" is truthy)."""
    if key not in table:
        return default
    value = table[key]
    if not isinstance(value, bool):
        raise GeardynInputError(f"{where}.{key}", value, "must be a TOML boolean: true or false (without quotes)")
    return value


def preset_path(name: str) -> Path:
    return Path(str(resources.files("geardyn.model.presets") / f"{name}.toml"))


def read_table(name_or_path: str | Path) -> tuple[dict, str]:
    """The parsed TOML of a preset name or a file path, and where it came from."""
    if isinstance(name_or_path, bool) or not isinstance(name_or_path, (str, os.PathLike)):
        raise GeardynInputError("system", name_or_path, f"must be a preset name ({', '.join(PRESETS)}) or a "
                                "gear-train file path")
    text_name = str(name_or_path)
    if text_name in PRESETS:
        path = preset_path(text_name)
    else:
        path = Path(text_name)
        if not path.exists():
            raise GeardynInputError("system", text_name,
                                    f"is neither a preset ({', '.join(PRESETS)}) nor an existing file")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh), str(path)
    except tomllib.TOMLDecodeError as exc:
        raise GeardynInputError(f"file {path}", "TOML", f"malformed: {exc}") from None
    except UnicodeDecodeError as exc:
        raise GeardynInputError(f"file {path}", f"byte {exc.start}", "is not a text file: a gear-train file is "
                                "UTF-8 TOML") from None
    except OSError as exc:
        raise GeardynInputError(f"file {path}", "read", str(exc)) from None


def train_from_table(data: dict, where: str = "file") -> tuple[GearTrain, dict[str, float]]:
    """GearTrain and dimensionless overrides from a parsed gear-train table."""
    _check_keys(data, TOP_KEYS, where)
    geometry = data.get("geometry", {})
    _check_keys(geometry, GEOMETRY_KEYS, "geometry")
    alpha_deg = _number(geometry, "pressure_angle_deg", "geometry", default=20.0)
    alpha = math.radians(alpha_deg)
    gear_tables = data.get("gears")
    if not isinstance(gear_tables, list) or len(gear_tables) < 2:
        raise GeardynInputError("gears", gear_tables, "must be an array of at least two [[gears]] tables")
    radii: dict[str, float] = {}
    gears_raw = []
    for i, g in enumerate(gear_tables):
        where_g = f"gears[{i}]"
        _check_keys(g, GEAR_KEYS, where_g)
        name = _text(g, "name", where_g) or None
        if name is None:
            raise GeardynInputError(f"{where_g}.name", None, "is required")
        _text(g, "role", where_g, choices=("input", "output"))
        where_g = f"gear {name}"
        if "teeth" in g:
            module = _number(geometry, "module", "geometry", positive=True)
            teeth = _number(g, "teeth", where_g, positive=True)
            if not float(teeth).is_integer():
                raise GeardynInputError(f"{where_g}.teeth", g["teeth"], "must be a whole number of teeth")
            pitch_radius = module * teeth / 2
            width = _number(g, "face_width", where_g, default=geometry.get("face_width"), positive=True) \
                if ("face_width" in g or "face_width" in geometry) else None
            density = _number(geometry, "density", "geometry", default=7850.0, positive=True)
            base_radius = _number(g, "base_radius", where_g, default=pitch_radius * math.cos(alpha), positive=True)
            if width is not None:
                disc_mass = density * math.pi * pitch_radius**2 * width   # solid disc at the pitch circle
                mass = _number(g, "mass", where_g, default=disc_mass, positive=True)
                inertia = _number(g, "inertia", where_g, default=0.5 * disc_mass * pitch_radius**2, positive=True)
            else:
                mass = _number(g, "mass", where_g, positive=True)
                inertia = _number(g, "inertia", where_g, positive=True)
        else:
            mass = _number(g, "mass", where_g, positive=True)
            inertia = _number(g, "inertia", where_g, positive=True)
            base_radius = _number(g, "base_radius", where_g, positive=True)
        radii[name] = base_radius
        gears_raw.append((name, g, mass, inertia, base_radius))
    inputs = [name for name, g, *_ in gears_raw if g.get("role", "output") == "input"]
    input_line_force = None
    if len(inputs) == 1:
        name, g, *_ = next(r for r in gears_raw if r[0] == inputs[0])
        input_line_force = _number(g, "torque", f"gear {name}") / radii[name]
    gears = []
    for name, g, mass, inertia, base_radius in gears_raw:
        where_g = f"gear {name}"
        if "load_share" in g:
            if input_line_force is None:
                raise GeardynInputError(f"{where_g}.load_share", g["load_share"],
                                        "needs exactly one gear with role = 'input' and a torque")
            if "torque" in g:
                raise GeardynInputError(f"{where_g}.load_share", g["load_share"], "give torque or load_share, not both")
            torque = _number(g, "load_share", where_g) * input_line_force * base_radius
        else:
            torque = _number(g, "torque", where_g, default=0.0)
        gears.append(Gear(name, mass, inertia, base_radius, torque, role=g.get("role", "output"),
                          bearing=_bearing(g.get("bearing"), mass, where_g),
                          teeth=int(g["teeth"]) if "teeth" in g else None))
    mesh_tables = data.get("meshes")
    if not isinstance(mesh_tables, list) or not mesh_tables:
        raise GeardynInputError("meshes", mesh_tables, "must be an array of [[meshes]] tables")
    base = Path(where).parent if where not in ("file", "") and Path(where).exists() else Path.cwd()
    meshes = [_mesh(m, i, alpha, {g.name: g for g in gears}, base) for i, m in enumerate(mesh_tables)]
    assumptions = data.get("assumptions", {})
    if not isinstance(assumptions, dict):
        raise GeardynInputError("assumptions", assumptions, "must be a table of key = \"text\"")
    for key in assumptions:
        _text(assumptions, key, "assumptions")
    train = GearTrain(tuple(gears), tuple(meshes), _number(data, "nominal_length", "file", positive=True),
                      reference_mesh=_text(data, "reference_mesh", ""), name=_text(data, "name", "", default=where),
                      description=_text(data, "description", "", default=""),
                      assumptions=tuple(f"{k}: {v}" for k, v in assumptions.items()))
    overrides = data.get("dimensionless", {})
    if not isinstance(overrides, dict):
        raise GeardynInputError("dimensionless", overrides, "must be a table of name = value")
    for key in overrides:
        _number(overrides, key, "dimensionless")
    return train, overrides


def _bearing(table: Any, mass: float, where: str) -> Bearing:
    if table is None:
        return Bearing(rigid=True, name=f"{where}.bearing")
    where_b = f"{where}.bearing"
    _check_keys(table, BEARING_KEYS, where_b)
    if _flag(table, "rigid", where_b):
        return Bearing(rigid=True, name=where_b)
    kx = _number(table, "stiffness_x", where_b, default=table.get("stiffness"))
    ky = _number(table, "stiffness_y", where_b, default=table.get("stiffness"))
    if "damping_ratio" in table and any(k in table for k in ("damping", "damping_x", "damping_y")):
        raise GeardynInputError(f"{where_b}.damping_ratio", table["damping_ratio"],
                                "give damping_ratio or damping (N s/m), not both")
    if "damping_ratio" in table:
        zeta = _number(table, "damping_ratio", where_b)
        if zeta < 0:
            raise GeardynInputError(f"{where_b}.damping_ratio", zeta, "must be >= 0")
        cx, cy = (2 * zeta * math.sqrt(max(k, 0) * mass) for k in (kx, ky))
    else:
        cx = _number(table, "damping_x", where_b, default=table.get("damping", 0.0))
        cy = _number(table, "damping_y", where_b, default=table.get("damping", 0.0))
    return Bearing(kx, ky, cx, cy, _number(table, "clearance", where_b, default=0.0), name=where_b)


def paper_projection(mesh: str, alpha: float) -> tuple[float, float, float]:
    """(nx, ny, r) of the paper's Eqs. 3-4 and MODEL_NOTES.md for mesh 12, 13 or 14."""
    s, c = math.sin(alpha), math.cos(alpha)
    return {"12": (-s, c, c), "13": (s, -c, -c), "14": (s, -c, -c)}[mesh]


def _harmonics(m: dict, key: str, where: str) -> tuple:
    """[[amplitude, phase_deg], ...] of a file as ((amplitude, phase_rad), ...)."""
    if key not in m:
        return ()
    value = m[key]
    if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value):
        raise GeardynInputError(f"{where}.{key}", value, "must be a list of [amplitude, phase_deg] pairs "
                                "(harmonics 2, 3, ...)")
    out = []
    for k, (amplitude, phase) in enumerate(value):
        for item, what in ((amplitude, "amplitude"), (phase, "phase_deg")):
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise GeardynInputError(f"{where}.{key}[{k}] {what}", item, "must be a number")
        out.append((require_finite(f"{where}.{key}[{k}] amplitude", amplitude),
                    math.radians(require_finite(f"{where}.{key}[{k}] phase_deg", phase))))
    return tuple(out)


def _excitation(m: dict, where: str, gears: dict, base: Path) -> dict:
    """Mesh keyword arguments of the excitation series (first harmonics, higher ones, sources)."""
    from geardyn.model.excitation import contact_ratio_series, te_series_from_csv

    out: dict = {}
    if "contact_ratio_stiffness" in m:
        table = m["contact_ratio_stiffness"]
        where_c = f"{where}.contact_ratio_stiffness"
        _check_keys(table, CONTACT_RATIO_KEYS, where_c)
        clash = [k for k in ("stiffness_variation", "stiffness_harmonics", "stiffness_phase_deg") if k in m]
        if clash:
            raise GeardynInputError(f"{where}.{clash[0]}", m[clash[0]], "give the stiffness as "
                                    "contact_ratio_stiffness or as stiffness_variation/stiffness_harmonics, not both")
        harmonics = table.get("harmonics", 5)
        if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
            raise GeardynInputError(f"{where_c}.harmonics", harmonics, "must be a whole number >= 1")
        ratio, pair, smooth = (_number(table, "contact_ratio", where_c), _number(table, "pair_ratio", where_c, 2.0),
                               _number(table, "smoothing", where_c, 0.05))
        try:
            series = contact_ratio_series(ratio, harmonics, pair, smooth)
        except GeardynInputError as exc:
            raise GeardynInputError(f"{where_c}.{exc.field}", exc.value, exc.rule) from None
        out.update(stiffness_variation=series[0][0], stiffness_phase=series[0][1], stiffness_harmonics=series[1:],
                   stiffness_source=f"contact ratio {ratio:g} (pair ratio {pair:g}, smoothing {smooth:g} of the "
                                    f"mesh period, {harmonics} harmonics)")
    else:
        out.update(stiffness_variation=_number(m, "stiffness_variation", where, default=0.0),
                   stiffness_phase=math.radians(_number(m, "stiffness_phase_deg", where, default=0.0)),
                   stiffness_harmonics=_harmonics(m, "stiffness_harmonics", where))
    if "measured_te" in m:
        table = m["measured_te"]
        where_t = f"{where}.measured_te"
        _check_keys(table, MEASURED_TE_KEYS, where_t)
        clash = [k for k in ("te_amplitude", "te_harmonics", "te_phase_deg") if k in m]
        if clash:
            raise GeardynInputError(f"{where}.{clash[0]}", m[clash[0]], "give the transmission error as "
                                    "measured_te or as te_amplitude/te_harmonics, not both")
        harmonics = table.get("harmonics", 3)
        if isinstance(harmonics, bool) or not isinstance(harmonics, int) or harmonics < 1:
            raise GeardynInputError(f"{where_t}.harmonics", harmonics, "must be a whole number >= 1")
        file = _text(table, "file", where_t)
        if file is None:
            raise GeardynInputError(f"{where_t}.file", None, "is required (a CSV of angle, error)")
        angle_unit = _text(table, "angle_unit", where_t, default="deg", choices=("deg", "rad", "m", "mesh_periods"))
        error_unit = _text(table, "error_unit", where_t, default="um", choices=("m", "mm", "um"))
        gear_name = _text(table, "gear", where_t, default=str(m["gears"][0]) if isinstance(m.get("gears"), list)
                          and m["gears"] else None)
        gear = gears.get(gear_name)
        if gear is None:
            raise GeardynInputError(f"{where_t}.gear", gear_name, f"no such gear (gears are {', '.join(gears)})")
        if angle_unit != "mesh_periods" and gear.teeth is None:
            raise GeardynInputError(f"{where_t}.gear", gear_name, f"angle_unit = {angle_unit!r} needs the gear's "
                                    "teeth (give teeth in its [[gears]] table, or angle_unit = 'mesh_periods')")
        path = Path(file) if Path(file).is_absolute() else base / file
        series, fit = te_series_from_csv(path, harmonics, angle_unit=angle_unit, error_unit=error_unit,
                                         teeth=gear.teeth, base_radius=gear.base_radius)
        out.update(te_amplitude=series[0][0], te_phase=series[0][1], te_harmonics=series[1:],
                   te_source=f"measured, {path.name}: {fit['samples']} samples, {harmonics} mesh harmonics, "
                             f"residual rms {fit['residual_rms'] * 1e6:.3g} um of {fit['rms'] * 1e6:.3g} um")
    else:
        out.update(te_amplitude=_number(m, "te_amplitude", where, default=0.0),
                   te_phase=math.radians(_number(m, "te_phase_deg", where, default=0.0)),
                   te_harmonics=_harmonics(m, "te_harmonics", where))
    return out


def _mesh(m: dict, i: int, alpha: float, gears: dict | None = None, base: Path | None = None) -> Mesh:
    where = f"meshes[{i}]"
    _check_keys(m, MESH_KEYS, where)
    name = _text(m, "name", where, default=str(i))
    key = _text(m, "key", where)
    where = f"mesh {name}"
    pair = m.get("gears")
    if not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(g, str) for g in pair):
        raise GeardynInputError(f"{where}.gears", pair, "must be a list of two gear names (strings)")
    if "phase" in m and "phase_deg" in m:
        raise GeardynInputError(f"{where}.phase_deg", m["phase_deg"], "give phase (rad) or phase_deg, not both")
    phase = math.radians(_number(m, "phase_deg", where)) if "phase_deg" in m else _number(m, "phase", where, default=0.0)
    kwargs = dict(mean_stiffness=_number(m, "mean_stiffness", where),
                  damping_ratio=_number(m, "damping_ratio", where, default=0.0),
                  backlash=_number(m, "backlash", where, default=0.0),
                  phase=phase, key=key, **_excitation(m, where, gears or {}, base or Path.cwd()))
    gear_a, gear_b = str(pair[0]), str(pair[1])
    if "geometry" in m:
        if "projection" in m:
            raise GeardynInputError(f"{where}.geometry", m["geometry"], "give projection or geometry, not both")
        geo = m["geometry"]
        _check_keys(geo, MESH_GEOMETRY_KEYS, f"{where}.geometry")
        mesh_alpha = math.radians(_number(geo, "pressure_angle_deg", f"{where}.geometry", default=math.degrees(alpha)))
        return Mesh.from_geometry(name, gear_a, gear_b, pressure_angle=mesh_alpha,
                                  line_of_centres=math.radians(_number(geo, "line_of_centres_deg", f"{where}.geometry")),
                                  gear_a_rotation=_text(geo, "gear_a_rotation", f"{where}.geometry", default="ccw",
                                                        choices=("ccw", "cw")), **kwargs)
    projection = m.get("projection")
    if isinstance(projection, str):
        options = ("paper-12", "paper-13", "paper-14")
        if projection not in options:
            raise GeardynInputError(f"{where}.projection", projection, f"must be [nx, ny, r] or one of {', '.join(options)}")
        projection = paper_projection(projection.split("-")[1], alpha)
    elif projection is None:
        raise GeardynInputError(f"{where}.projection", None, "is required (or give [meshes.geometry])")
    elif not isinstance(projection, list) or len(projection) != 3:
        raise GeardynInputError(f"{where}.projection", projection, "must be [nx, ny, r]")
    else:
        nx, ny = (require_finite(f"{where}.projection", v) for v in projection[:2])
        norm = math.hypot(nx, ny)
        if norm != 0.0 and abs(norm - 1.0) > 1e-6:
            raise GeardynInputError(f"{where}.projection", projection,
                                    f"(nx, ny) must be a unit vector along the line of action (|(nx, ny)| = {norm:.6g})")
    return Mesh(name, gear_a, gear_b, projection=tuple(projection), **kwargs)


def as_system(system, field: str = "system") -> DimensionlessSystem:
    """A DimensionlessSystem as given, or loaded from a preset name or gear-train file path."""
    if isinstance(system, DimensionlessSystem):
        return system
    if isinstance(system, (str, os.PathLike)) and not isinstance(system, bool):
        return load(system)
    raise GeardynInputError(field, system, "must be a DimensionlessSystem (geardyn.load(...)), a preset name "
                            f"({', '.join(PRESETS)}) or a gear-train TOML file path")


def load_train(name_or_path: str | Path) -> tuple[GearTrain, dict[str, float]]:
    """The physical gear train of a preset or file, and the file's parameter overrides.

    Parameters
    ----------
    name_or_path : str or Path
        A preset name or a TOML file.

    Returns
    -------
    (GearTrain, dict)
        The train in SI units and the ``[parameters]`` overrides of the file (may be empty).

    Raises
    ------
    GeardynInputError
        For an unknown preset, a missing or malformed file or a bad field value.

    Examples
    --------
    >>> train, overrides = load_train("single-pair")
    >>> train.name, type(overrides).__name__
    ('single-pair', 'dict')
    """
    data, where = read_table(name_or_path)
    return train_from_table(data, where)


def load(name_or_path: str | Path = "locomotive", variant: str | None = None, **overrides: float) -> DimensionlessSystem:
    """The dimensionless system of a preset or of a gear-train file.

    Parameters
    ----------
    name_or_path : str or Path
        A preset name (``"locomotive"``, ``"single-pair"``) or a gear-train TOML file.
    variant : str, optional
        A model variant (``geardyn.model.variants.VARIANTS``, names joined by ``+``;
        ``"derived"`` for none); replaces the file's ``variant`` key.
    **overrides : float
        Dimensionless parameters by name, applied last.

    Returns
    -------
    DimensionlessSystem

    Raises
    ------
    GeardynInputError
        For an unknown preset, a missing or malformed file, a bad field value, an
        unknown variant or an unknown parameter name.

    Examples
    --------
    >>> import geardyn
    >>> geardyn.load("single-pair", omega=0.8)["omega"]
    0.8
    >>> load("locomotive", variant="eq11-sign-fixed").variant
    ('eq11-sign-fixed',)
    >>> geardyn.load("no-such-preset")
    Traceback (most recent call last):
    ...
    geardyn.errors.GeardynInputError: ...
    """
    data, where = read_table(name_or_path)
    train, file_overrides = train_from_table(data, where)
    file_variant = _text(data, "variant", "")
    try:
        system = DimensionlessSystem(train, variant=variant if variant is not None else file_variant)
    except GeardynInputError as exc:
        if variant is None and file_variant is not None:
            raise GeardynInputError(f"file {where}: variant", file_variant, exc.rule) from None
        raise
    if file_overrides:
        system = system.with_params(**file_overrides)
    if overrides:
        system = system.with_params(**overrides)
    return system
