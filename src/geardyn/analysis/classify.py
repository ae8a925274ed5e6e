"""Motion classification: response period n, impacts p and q, impact state I.

Labels follow the paper: `n-p-q` (period n forcing periods, p drive-flank and q
back-flank impacts per response period) and `nT-I` (I = 0 no impact, 1 one flank,
2 both flanks). Motions with no period up to the limit are told apart by the largest
Lyapunov exponent: "chaos" (positive), "QP" (zero within the tolerance: quasi-periodic),
"long-period" (negative: a stable motion whose period exceeds the limit or whose
transient has not died out), or "aperiodic" when no exponent was computed.
"""

from __future__ import annotations

import numpy as np

from geardyn.schema import Motion, MotionKind

DEFAULT_MAX_PERIOD = 128
#: sigma_n points closer than this (dimensionless x and x') are the same point
DEFAULT_PERIOD_TOLERANCE = 1e-4
#: |lambda| below this (per unit tau) is read as zero: quasi-periodic, not chaotic
DEFAULT_LYAPUNOV_TOLERANCE = 5e-3


def detect_period(points: np.ndarray, max_period: int = DEFAULT_MAX_PERIOD,
                  tolerance: float = DEFAULT_PERIOD_TOLERANCE, min_repeats: int = 2) -> int:
    """Smallest n <= max_period with points[k + n] == points[k] (within tolerance) over the window.

    points: (K, d) consecutive sigma_n points, oldest first. The whole window must repeat
    with period n and hold at least `min_repeats` response periods; 0 if none does.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[:, None]
    if not np.isfinite(pts).all():
        return 0
    K = len(pts)
    for n in range(1, min(max_period, K // min_repeats) + 1):
        if K - n < 1:
            break
        if np.abs(pts[n:] - pts[:-n]).max() <= tolerance:
            return n
    return 0


def detect_periods(points: np.ndarray, max_period: int = DEFAULT_MAX_PERIOD,
                   tolerance: float = DEFAULT_PERIOD_TOLERANCE, min_repeats: int = 2) -> np.ndarray:
    """:func:`detect_period` of many point sequences at once, with the same answer for each.

    Parameters
    ----------
    points : ndarray, shape (K, M, d)
        M sequences of K consecutive sigma_n points (oldest first), d features each.
    max_period, tolerance, min_repeats
        As in :func:`detect_period`.

    Returns
    -------
    ndarray of int, shape (M,)
        ``detect_period(points[:, m], ...)`` for every m (0: no period).

    Examples
    --------
    >>> P = np.zeros((12, 2, 1))
    >>> P[:, 0, 0] = np.arange(12) % 3
    >>> P[:, 1, 0] = np.arange(12)
    >>> detect_periods(P, tolerance=1e-9).tolist()
    [3, 0]
    """
    pts = np.asarray(points, dtype=float)
    K, M = pts.shape[0], pts.shape[1]
    out = np.zeros(M, dtype=np.int64)
    pending = np.isfinite(pts).all(axis=(0, 2))
    n_max = min(max_period, K // min_repeats)
    if n_max < 1 or K < 2:
        return out
    # a sequence of period n repeats at its last point too: that one comparison for every n at
    # once leaves the full test to the few candidates (aperiodic members have almost none)
    with np.errstate(invalid="ignore"):
        candidate = np.abs(pts[K - 1 - np.arange(1, n_max + 1)] - pts[K - 1][None]).max(axis=2) <= tolerance
    for n in np.flatnonzero(candidate.any(axis=1)) + 1:     # n <= K // 2: a window always remains
        if not pending.any():
            break
        members = np.flatnonzero(pending & candidate[n - 1])
        if members.size == 0:
            continue
        with np.errstate(invalid="ignore"):
            repeats = np.abs(pts[n:, members] - pts[:-n, members]).max(axis=(0, 2)) <= tolerance
        hit = members[repeats]
        out[hit] = n
        pending[hit] = False
    return out


def impact_state(p: int, q: int) -> int:
    """I = 0 no impact, 1 impacts on one flank only, 2 on both flanks."""
    return int(p > 0) + int(q > 0)


def label_npq(n: int, p: int, q: int) -> str:
    """``n-p-q`` of a periodic motion (see schema.Motion.npq)."""
    return Motion(MotionKind.PERIODIC, n, p, q).npq


def label_nti(n: int, state: int) -> str:
    """``nT-I`` of a periodic motion with impact state I."""
    return f"{n}T-{state}"


#: the motion of one mesh (schema.Motion); the former name
MeshMotion = Motion


def classify_mesh(section: np.ndarray, impacts_drive: np.ndarray, impacts_back: np.ndarray,
                  lyapunov: float = np.nan, *, max_period: int = DEFAULT_MAX_PERIOD,
                  tolerance: float = DEFAULT_PERIOD_TOLERANCE,
                  lyapunov_tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE, period: int | None = None) -> Motion:
    """Classify one mesh from its sigma_n points and per-period impact counts.

    section: (K, d) sigma_n points (x, x'), impacts_*: (K-1,) or (K,) impacts in each forcing period.
    period: ``detect_period(section, max_period, tolerance)`` when already known (e.g. from
    :func:`detect_periods` over many meshes at once); the section is then not looked at.
    """
    n = detect_period(section, max_period, tolerance) if period is None else int(period)
    p, q = impacts_per_period(impacts_drive, impacts_back, n)
    return motion_of(n, int(p), int(q), lyapunov, lyapunov_tolerance)


def impacts_per_period(impacts_drive: np.ndarray, impacts_back: np.ndarray, period) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) of many meshes at once, as :func:`classify_mesh` counts them.

    impacts_*: (K, ...) impacts in each of K forcing periods; period: (...) each mesh's
    response period n (0: none). A periodic mesh's p and q are its mean impacts per
    response period over the last whole repeats of n in the window, rounded to the nearest
    integer (half to even); a mesh without a period, or with n > K, gets the window's totals.
    """
    drive = np.asarray(impacts_drive, dtype=np.int64)
    back = np.asarray(impacts_back, dtype=np.int64)
    K = drive.shape[0]
    n = np.asarray(period, dtype=np.int64)
    repeats = np.where(n > 0, K // np.maximum(n, 1), 0)
    averaged = repeats > 0
    first = np.where(averaged, K - repeats * n, 0)[None]       # the first period counted
    divisor = np.where(averaged, repeats, 1)

    def counted(impacts):
        running = np.concatenate([np.zeros((1,) + impacts.shape[1:], dtype=np.int64), np.cumsum(impacts, axis=0)])
        return np.rint((running[K] - np.take_along_axis(running, first, axis=0)[0]) / divisor).astype(np.int64)

    return counted(drive), counted(back)


def motion_of(period: int, p: int, q: int, lyapunov: float = np.nan,
              lyapunov_tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE) -> Motion:
    """The Motion of a mesh with response period n (0: none; its kind then from the
    Lyapunov exponent) and impact counts p, q from :func:`impacts_per_period`."""
    if period > 0:
        return Motion(MotionKind.PERIODIC, period, p, q)
    return Motion(motion_kind(lyapunov, lyapunov_tolerance), 0, p, q)


def motion_kind(lyapunov: float, tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE) -> MotionKind:
    """Kind of a motion without a period, from its largest Lyapunov exponent.

    Examples
    --------
    >>> motion_kind(0.07), motion_kind(-0.05), motion_kind(float("nan"))
    (<MotionKind.CHAOTIC: 'chaotic'>, <MotionKind.LONG_PERIOD: 'long-period'>, <MotionKind.APERIODIC: 'aperiodic'>)
    """
    if not np.isfinite(lyapunov):
        return MotionKind.APERIODIC
    if lyapunov > tolerance:
        return MotionKind.CHAOTIC
    if lyapunov >= -tolerance:
        return MotionKind.QUASI_PERIODIC
    return MotionKind.LONG_PERIOD


def aperiodic_kind(lyapunov: float, tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE) -> str:
    """The stored word of a motion without a period (``chaos``, ``QP``, ``long-period``, ``aperiodic``)."""
    return Motion(motion_kind(lyapunov, tolerance)).npq


def settled_period(points: np.ndarray, max_period: int = DEFAULT_MAX_PERIOD,
                   tolerance: float = DEFAULT_PERIOD_TOLERANCE, min_compared: int = 8) -> int:
    """Smallest n whose latest points repeat: the trailing max(2n, n + min_compared) points
    satisfy P[k + n] == P[k]. Older (transient) points are not looked at."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim == 1:
        pts = pts[:, None]
    K = len(pts)
    longest = min(max_period, K - min_compared, K // 2)
    if longest < 1 or not np.isfinite(pts[-1]).all():
        return 0
    # necessary condition, for every n at once: the last point returns after n periods
    back = pts[K - 2::-1][:longest]                     # P[-2], P[-3], ... = P[-1 - n]
    candidates = np.flatnonzero(np.abs(back - pts[-1]).max(axis=1) <= tolerance) + 1
    for n in candidates:
        window = max(2 * n, n + min_compared)
        if window > K:
            break
        tail = pts[K - window:]
        if np.isfinite(tail).all() and np.abs(tail[n:] - tail[:-n]).max() <= tolerance:
            return int(n)
    return 0


def settled_periods(points: np.ndarray, max_period: int = DEFAULT_MAX_PERIOD,
                    tolerance: float = DEFAULT_PERIOD_TOLERANCE, min_compared: int = 8) -> np.ndarray:
    """:func:`settled_period` of many members at once, with the same answer for each.

    Parameters
    ----------
    points : ndarray, shape (K, M, d)
        The latest K sigma_n points (oldest first) of M members, d features each.
    max_period, tolerance, min_compared
        As in :func:`settled_period`.

    Returns
    -------
    ndarray of int, shape (M,)
        The smallest repeating n of each member (0: none), equal to
        ``settled_period(points[:, m], ...)`` for every m (the same comparisons of the
        same numbers, taken over all members in one array operation).

    Examples
    --------
    >>> P = np.zeros((20, 2, 1))
    >>> P[:, 0, 0] = np.arange(20) % 2          # member 0 repeats every 2 points
    >>> P[:, 1, 0] = np.arange(20)              # member 1 never repeats
    >>> settled_periods(P, tolerance=1e-9).tolist()
    [2, 0]
    """
    pts = np.asarray(points, dtype=float)
    K, M = pts.shape[0], pts.shape[1]
    out = np.zeros(M, dtype=np.int64)
    longest = min(max_period, K - min_compared, K // 2)
    if longest < 1 or M == 0:
        return out
    last = pts[-1]
    pending = np.isfinite(last).all(axis=1)
    # necessary condition, for every n and member at once: the last point returns after n periods
    back = pts[K - 2::-1][:longest]                      # P[-1 - n] for n = 1 .. longest
    candidate = (np.abs(back - last[None]).max(axis=2) <= tolerance) & pending[None, :]
    for n in np.flatnonzero(candidate.any(axis=1)) + 1:
        members = np.flatnonzero(candidate[n - 1] & pending)
        if members.size == 0:
            continue
        window = max(2 * n, n + min_compared)
        tail = pts[K - window:, members]
        finite = np.isfinite(tail).all(axis=(0, 2))
        with np.errstate(invalid="ignore"):
            repeats = np.abs(tail[n:] - tail[:-n]).max(axis=(0, 2)) <= tolerance
        hit = members[finite & repeats]
        out[hit] = n
        pending[hit] = False
        if not pending.any():
            break
    return out
