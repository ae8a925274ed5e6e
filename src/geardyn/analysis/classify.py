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
                  lyapunov_tolerance: float = DEFAULT_LYAPUNOV_TOLERANCE) -> Motion:
    """Classify one mesh from its sigma_n points and per-period impact counts.

    section: (K, d) sigma_n points (x, x'), impacts_*: (K-1,) or (K,) impacts in each forcing period.
    """
    n = detect_period(section, max_period, tolerance)
    drive = np.asarray(impacts_drive, dtype=int)
    back = np.asarray(impacts_back, dtype=int)
    if n > 0:
        repeats = len(drive) // n
        if repeats == 0:
            p, q = int(drive.sum()), int(back.sum())
        else:
            used = slice(len(drive) - repeats * n, len(drive))
            p = int(round(drive[used].sum() / repeats))
            q = int(round(back[used].sum() / repeats))
        return Motion(MotionKind.PERIODIC, n, p, q)
    return Motion(motion_kind(lyapunov, lyapunov_tolerance), 0, int(drive.sum()), int(back.sum()))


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
