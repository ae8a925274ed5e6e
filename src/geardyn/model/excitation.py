"""Mesh excitation as Fourier series: the contact-ratio stiffness wave, measured transmission error.

A mesh is excited through its stiffness and its transmission error (TE), both periodic
in the mesh angle theta = omega tau + psi (one period per tooth mesh):

    k(theta) / k_m = 1 + sum_{h=1}^{H_k} eps_h cos(h theta + phi_h)
    e(theta)       =     sum_{h=1}^{H_e} e_h   cos(h theta + phi_h)

The first harmonic's amplitudes are the classic parameters (k_a = eps_1, e_m = e_1);
with one harmonic and phi_1 = 0 this is exactly the paper's model. A series is a
tuple of (amplitude, phase) pairs, h = 1, 2, ... . This module builds series from
engineering descriptions and evaluates them; it has no numba.

* `contact_ratio_series`: the single/double tooth-pair stiffness of a spur mesh with
  contact ratio 1 < eps_alpha < 2, a rectangular wave smoothed by linear ramps (closed
  form below), normalised to its mean.
* `te_series_from_samples`, `read_te_csv`: a measured TE (angle or roll position,
  error) turned into mesh harmonics by linear least squares (the FFT when the samples
  are uniform over whole mesh periods).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from geardyn.errors import GeardynInputError, require_finite, require_int, require_positive

Series = tuple[tuple[float, float], ...]

#: units of the error column of a TE file, in metres
ERROR_UNITS = {"m": 1.0, "mm": 1e-3, "um": 1e-6}
#: units of the angle column: "deg"/"rad" turn a gear (times its teeth = mesh angle),
#: "m" is the roll distance along the line of action (divided by the base radius = gear angle),
#: "mesh_periods" counts tooth meshes directly
ANGLE_UNITS = ("deg", "rad", "m", "mesh_periods")


def evaluate(series: Series, theta) -> np.ndarray:
    """sum_h A_h cos(h theta + phi_h) at the mesh angles theta (rad).

    Parameters
    ----------
    series : sequence of (amplitude, phase)
        Harmonics h = 1, 2, ... .
    theta : array_like
        Mesh angles (rad).

    Returns
    -------
    numpy.ndarray
        The series' values, shape of theta.

    Examples
    --------
    >>> float(evaluate(((0.2, 0.0), (0.1, math.pi)), 0.0))
    0.1
    """
    theta = np.asarray(theta, dtype=float)
    out = np.zeros_like(theta)
    for h, (amplitude, phase) in enumerate(series, start=1):
        out = out + amplitude * np.cos(h * theta + phase)
    return out


def check_series(field: str, series) -> Series:
    """A series as a tuple of (amplitude >= 0, finite phase) pairs; one-line error otherwise.

    Parameters
    ----------
    field : str
        The name the error reports.
    series : sequence of pairs
        (amplitude, phase in rad) per harmonic.

    Returns
    -------
    tuple of (float, float)

    Raises
    ------
    GeardynInputError
        Not a sequence of pairs, a negative or non-finite amplitude, a non-finite phase.

    Examples
    --------
    >>> check_series("s", [(0.1, 0)])
    ((0.1, 0.0),)
    """
    if isinstance(series, (str, bytes)) or not hasattr(series, "__len__"):
        raise GeardynInputError(field, series, "must be a list of [amplitude, phase] pairs")
    out = []
    for h, pair in enumerate(series, start=1):
        if isinstance(pair, (str, bytes)) or not hasattr(pair, "__len__") or len(pair) != 2:
            raise GeardynInputError(f"{field}[{h - 1}]", pair, "must be a pair [amplitude, phase]")
        amplitude = require_finite(f"{field}[{h - 1}] amplitude", pair[0])
        if amplitude < 0:
            raise GeardynInputError(f"{field}[{h - 1}] amplitude", pair[0],
                                    "must be >= 0 (a sign is a phase of pi)")
        out.append((amplitude, require_finite(f"{field}[{h - 1}] phase", pair[1])))
    return tuple(out)


def stiffness_minimum(series: Series) -> float:
    """min over theta of 1 + sum_h A_h cos(h theta + phi_h) (sampled at 64 H points per period).

    Parameters
    ----------
    series : sequence of (amplitude, phase)

    Returns
    -------
    float
        The smallest relative stiffness; the model needs it > 0.

    Examples
    --------
    >>> round(stiffness_minimum(((0.2, 0.0),)), 12)
    0.8
    """
    if not series:
        return 1.0
    n = 64 * len(series)
    theta = 2 * math.pi * np.arange(n) / n
    return float(1.0 + evaluate(series, theta).min())


# ------------------------------------------------------------------ contact-ratio stiffness
def _contact_ratio_checks(contact_ratio, pair_ratio, smoothing):
    eps = require_finite("contact_ratio", contact_ratio)
    if not 1.0 < eps < 2.0:
        raise GeardynInputError("contact_ratio", contact_ratio,
                                "must be between 1 and 2 (one or two tooth pairs in contact)")
    r = require_finite("pair_ratio", pair_ratio)
    if r < 1.0:
        raise GeardynInputError("pair_ratio", pair_ratio, "must be >= 1 (two pairs are at least as stiff as one)")
    d = eps - 1.0
    s = require_finite("smoothing", smoothing)
    if not 0.0 <= s <= min(d, 1.0 - d):
        raise GeardynInputError("smoothing", smoothing, f"must be between 0 and min(eps - 1, 2 - eps) = "
                                f"{min(d, 1.0 - d):.6g} (the ramp, as a fraction of the mesh period, must fit "
                                "in both the single- and the double-contact zone)")
    return eps, r, d, s


def contact_ratio_wave(theta, contact_ratio: float, pair_ratio: float = 2.0, smoothing: float = 0.05) -> np.ndarray:
    """The smoothed single/double tooth-pair stiffness k(theta)/k_mean, exactly (no truncation).

    Over one mesh period the double-contact zone lasts d = contact_ratio - 1 of the
    period, centred on theta = 0, where the stiffness is `pair_ratio` times the
    single-pair one; the steps are replaced by linear ramps `smoothing` periods long
    (the rectangular wave convolved with a box of that width).

    Parameters
    ----------
    theta : array_like
        Mesh angles (rad).
    contact_ratio : float
        Transverse contact ratio, 1 < contact_ratio < 2.
    pair_ratio : float
        Stiffness in double contact over that in single contact (>= 1; 2 for equal pairs).
    smoothing : float
        Ramp length as a fraction of the mesh period, 0 <= smoothing <= min(d, 1 - d).

    Returns
    -------
    numpy.ndarray
        Stiffness relative to its mean.

    Raises
    ------
    GeardynInputError
        A contact ratio outside (1, 2), pair_ratio < 1, a smoothing that does not fit.

    Examples
    --------
    >>> w = contact_ratio_wave(np.linspace(0, 2 * np.pi, 4001)[:-1], 1.6)
    >>> round(float(w.mean()), 9)
    1.0
    """
    _, r, d, s = _contact_ratio_checks(contact_ratio, pair_ratio, smoothing)
    u = np.abs(((np.asarray(theta, dtype=float) / (2 * math.pi)) + 0.5) % 1.0 - 0.5)   # |distance| to 0, periods
    if s > 0:
        zone = np.clip((d / 2 + s / 2 - u) / s, 0.0, 1.0)   # 1 inside, linear over the ramp, 0 outside
    else:
        zone = (u < d / 2).astype(float)
    mean = 1.0 + (r - 1.0) * d
    return (1.0 + (r - 1.0) * zone) / mean


def contact_ratio_series(contact_ratio: float, harmonics: int, pair_ratio: float = 2.0,
                         smoothing: float = 0.05) -> Series:
    """Fourier series of `contact_ratio_wave`, relative to the mean stiffness, in closed form.

    With d = contact_ratio - 1, r = pair_ratio and ramp length s (fractions of a period),

        k(theta)/k_mean = 1 + sum_h a_h cos(h theta),
        a_h = 2 (r - 1) / (1 + (r - 1) d) * sin(pi h d) / (pi h) * sinc(h s),

    sinc(x) = sin(pi x)/(pi x) (the box smoothing's transfer function). A negative a_h
    is returned as amplitude |a_h| with phase pi.

    Parameters
    ----------
    contact_ratio : float
        1 < contact_ratio < 2.
    harmonics : int
        Number of harmonics kept (>= 1).
    pair_ratio : float
        Double- over single-pair stiffness (>= 1).
    smoothing : float
        Ramp length, fraction of the mesh period.

    Returns
    -------
    tuple of (amplitude, phase)
        h = 1 .. harmonics; amplitude relative to the mean stiffness, phase 0 or pi.

    Raises
    ------
    GeardynInputError
        Bad contact ratio, pair ratio, smoothing or harmonic count.

    Examples
    --------
    >>> [round(a, 4) for a, _ in contact_ratio_series(1.5, 3, smoothing=0.0)]
    [0.4244, 0.0, 0.1415]
    """
    _, r, d, s = _contact_ratio_checks(contact_ratio, pair_ratio, smoothing)
    n = require_int("harmonics", harmonics, minimum=1)
    out = []
    for h in range(1, n + 1):
        a = 2.0 * (r - 1.0) / (1.0 + (r - 1.0) * d) * math.sin(math.pi * h * d) / (math.pi * h) * float(np.sinc(h * s))
        if abs(a) < 1e-15:
            a = 0.0
        out.append((abs(a), 0.0 if a >= 0 else math.pi))
    return tuple(out)


# ------------------------------------------------------------------ measured transmission error
def te_series_from_samples(mesh_angle, error, harmonics: int) -> tuple[Series, dict]:
    """Mesh harmonics of a sampled transmission error, by linear least squares.

    Fits e(theta) = c_0 + sum_h (alpha_h cos h theta + beta_h sin h theta) to the samples
    and returns A_h = hypot(alpha_h, beta_h), phi_h = atan2(-beta_h, alpha_h) (so that
    alpha cos + beta sin = A cos(h theta + phi)). The mean c_0 is a static offset of the
    mesh, not an excitation, and is dropped (reported). For samples uniform over whole
    mesh periods this is the discrete Fourier transform.

    Parameters
    ----------
    mesh_angle : array_like
        Mesh angles theta of the samples (rad; one tooth mesh is 2 pi).
    error : array_like
        Transmission error at those angles (m).
    harmonics : int
        Number of mesh harmonics to fit (>= 1; at most (samples - 1) / 2).

    Returns
    -------
    series : tuple of (amplitude in m, phase in rad)
    fit : dict
        ``mean`` (m), ``rms`` of the data about its mean and ``residual_rms`` of the fit
        (m): what the mesh orders do not explain (e.g. once-per-revolution content).

    Raises
    ------
    GeardynInputError
        Too few samples, non-finite values, angles not increasing or spanning less than
        one mesh period.

    Examples
    --------
    >>> th = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    >>> s, fit = te_series_from_samples(th, 1e-6 * np.cos(2 * th + 0.5), 2)
    >>> round(s[1][0] * 1e6, 9), round(s[1][1], 9)
    (1.0, 0.5)
    """
    n = require_int("harmonics", harmonics, minimum=1)
    theta = np.asarray(mesh_angle, dtype=float).ravel()
    e = np.asarray(error, dtype=float).ravel()
    if theta.size != e.size:
        raise GeardynInputError("transmission error samples", (theta.size, e.size), "need one error per angle")
    if not (np.isfinite(theta).all() and np.isfinite(e).all()):
        bad = int(np.flatnonzero(~(np.isfinite(theta) & np.isfinite(e)))[0])
        raise GeardynInputError(f"transmission error sample {bad}", (float(theta[bad]), float(e[bad])),
                                "must be finite numbers")
    if theta.size < 2 * n + 1:
        raise GeardynInputError("harmonics", n, f"needs at least 2 * harmonics + 1 = {2 * n + 1} samples "
                                f"(the data have {theta.size})")
    if np.any(np.diff(theta) <= 0):
        bad = int(np.flatnonzero(np.diff(theta) <= 0)[0]) + 1
        raise GeardynInputError(f"transmission error sample {bad}", float(theta[bad]),
                                "angles must increase strictly")
    span = theta[-1] - theta[0] + (theta[-1] - theta[0]) / (theta.size - 1)
    if span < 2 * math.pi * (1 - 1e-9):
        raise GeardynInputError("transmission error angles", round(span / (2 * math.pi), 6),
                                "must span at least one mesh period (the data cover this many)")
    columns = [np.ones_like(theta)]
    for h in range(1, n + 1):
        columns += [np.cos(h * theta), np.sin(h * theta)]
    A = np.stack(columns, axis=1)
    coef, *_ = np.linalg.lstsq(A, e, rcond=None)
    if np.linalg.matrix_rank(A) < A.shape[1]:
        raise GeardynInputError("harmonics", n, "are not resolved by these samples (too coarse for that many "
                                "harmonics); use fewer")
    series = []
    for h in range(1, n + 1):
        alpha, beta = coef[2 * h - 1], coef[2 * h]
        series.append((float(math.hypot(alpha, beta)), float(math.atan2(-beta, alpha))))
    residual = e - A @ coef
    fit = {"mean": float(coef[0]), "rms": float(np.sqrt(np.mean((e - e.mean()) ** 2))),
           "residual_rms": float(np.sqrt(np.mean(residual ** 2))), "samples": int(theta.size)}
    return tuple(series), fit


def read_te_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """The two columns (angle or position, error) of a transmission-error CSV file.

    Comma-separated; lines starting with ``#`` and one header line (first non-comment
    line, if it is not numeric) are skipped; extra columns are refused.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    angle, error : numpy.ndarray
        As written in the file (units are the caller's: see `te_series_from_csv`).

    Raises
    ------
    GeardynInputError
        A missing or unreadable file, a row without exactly two numbers, NaN or inf.

    Examples
    --------
    >>> import tempfile, os
    >>> f = tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False)
    >>> _ = f.write("angle_deg,error_um\\n0,1\\n1,2\\n"); f.close()
    >>> read_te_csv(f.name)[1].tolist()
    [1.0, 2.0]
    >>> os.unlink(f.name)
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise GeardynInputError("measured_te.file", str(path), "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GeardynInputError("measured_te.file", str(path), f"cannot be read as text: {exc}") from None
    rows = []
    header_seen = False
    for number, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        try:
            values = [float(cell) for cell in row]
        except ValueError:
            if not rows and not header_seen:
                header_seen = True
                continue
            raise GeardynInputError(f"{path.name} line {number}", ",".join(row),
                                    "must be two numbers: angle (or position), error") from None
        if len(values) != 2:
            raise GeardynInputError(f"{path.name} line {number}", ",".join(row),
                                    "must have exactly two columns: angle (or position), error")
        if not all(math.isfinite(v) for v in values):
            raise GeardynInputError(f"{path.name} line {number}", ",".join(row), "must be finite numbers (no NaN/inf)")
        rows.append(values)
    if not rows:
        raise GeardynInputError("measured_te.file", str(path), "holds no data rows")
    data = np.array(rows)
    return data[:, 0], data[:, 1]


def te_series_from_csv(path: str | Path, harmonics: int, *, angle_unit: str = "deg", error_unit: str = "um",
                       teeth: int | None = None, base_radius: float | None = None) -> tuple[Series, dict]:
    """Mesh harmonics (amplitude in m, phase in rad) of a measured TE file.

    Parameters
    ----------
    path : str or Path
        CSV of angle (or roll position) and error; see `read_te_csv`.
    harmonics : int
        Mesh harmonics to keep (>= 1).
    angle_unit : {"deg", "rad", "m", "mesh_periods"}
        "deg"/"rad": rotation of the gear the TE is measured against (mesh angle = teeth x
        angle); "m": roll distance along the line of action (gear angle = position /
        base_radius); "mesh_periods": position in tooth meshes.
    error_unit : {"m", "mm", "um"}
        Unit of the error column.
    teeth : int, optional
        Tooth number of that gear (needed unless angle_unit is "mesh_periods").
    base_radius : float, optional
        Its base radius in m (needed for angle_unit "m").

    Returns
    -------
    series : tuple of (amplitude in m, phase in rad)
    fit : dict
        As `te_series_from_samples`, plus the file and the units.

    Raises
    ------
    GeardynInputError
        Malformed file or a unit, tooth number or base radius missing or wrong.

    Examples
    --------
    >>> import tempfile, os
    >>> f = tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False)
    >>> for k in range(40):
    ...     _ = f.write(f"{k / 40},{2 * math.cos(2 * math.pi * k / 40)}\\n")
    >>> f.close()
    >>> s, _ = te_series_from_csv(f.name, 1, angle_unit="mesh_periods")
    >>> round(s[0][0] * 1e6, 9)
    2.0
    >>> os.unlink(f.name)
    """
    if angle_unit not in ANGLE_UNITS:
        raise GeardynInputError("measured_te.angle_unit", angle_unit, f"must be one of {', '.join(ANGLE_UNITS)}")
    if error_unit not in ERROR_UNITS:
        raise GeardynInputError("measured_te.error_unit", error_unit, f"must be one of {', '.join(ERROR_UNITS)}")
    angle, error = read_te_csv(path)
    if angle_unit == "mesh_periods":
        theta = 2 * math.pi * angle
    else:
        if teeth is None:
            raise GeardynInputError("measured_te.gear", None, f"angle_unit = {angle_unit!r} needs the "
                                    "gear the angle is measured on, with its teeth (mesh angle = teeth x angle)")
        z = require_positive("teeth", teeth)
        if angle_unit == "m":
            if base_radius is None:
                raise GeardynInputError("measured_te.angle_unit", "m", "needs the gear's base radius")
            gear_angle = angle / require_positive("base_radius", base_radius)
        else:
            gear_angle = np.radians(angle) if angle_unit == "deg" else angle
        theta = z * gear_angle
    series, fit = te_series_from_samples(theta, error * ERROR_UNITS[error_unit], harmonics)
    fit.update(file=str(path), angle_unit=angle_unit, error_unit=error_unit)
    return series, fit
