"""Clearance surfaces as switching functions, and where a step's extension crosses one.

Switching functions, in this order: for every mesh j, x_j - b_j and x_j + b_j; then for
every bearing coordinate i, p_i - gap_i and p_i + gap_i. The dead zone has a kink on each
of them, so the adaptive controller ends steps on them, and the crossing observer counts
impacts on them. Each function has a `side` (+1 or -1): the sign of its value or, on the
surface (round-off), the side the trajectory is heading to, so a root just landed on is
not found again. Values come from `observe` (generated): obs = (x, v, K_v per mesh;
position, rate per bearing coordinate).
"""

import math

#: |g| <= this * (1 + gap) counts as lying on a switching surface (round-off level)
LANDING_TOLERANCE = 3e-14


def n_surfaces():
    return 2 * (N_MESH + N_BEARING)  # noqa: F821 (generated constants)


def surface_tables(p, surfaces):
    """Per surface of one member: observed position index, rate index, level and tolerance."""
    position, rate, level, tol = surfaces
    for e in range(n_surfaces()):
        if e < 2 * N_MESH:  # noqa: F821
            j = e // 2
            gap = p[O_MESH_GAP + j]  # noqa: F821
            position[e] = j
            rate[e] = N_MESH + j  # noqa: F821
        else:
            i = (e - 2 * N_MESH) // 2  # noqa: F821
            gap = p[O_BEARING_GAP + i]  # noqa: F821
            position[e] = 3 * N_MESH + i  # noqa: F821
            rate[e] = 3 * N_MESH + N_BEARING + i  # noqa: F821
        level[e] = surface_sign(e) * gap
        tol[e] = LANDING_TOLERANCE * (1.0 + abs(gap))


def surface_sign(e):
    """+1 for the upper surface of a pair (x - b: the flank the deformation reaches past +b), -1 for the lower."""
    return 1 if e % 2 == 0 else -1


def surface(e, obs, surfaces):
    """(value, rate) of switching function e at an observed point."""
    return obs[surfaces[0][e]] - surfaces[2][e], obs[surfaces[1][e]]


def engagement_from_sides(side, engaged):
    """Contacts of a step's interior from the surfaces' sides at its start: a dead zone is
    engaged past its upper surface (side +1 of x - b) or below its lower one (side -1 of x + b)."""
    for q in range(N_MESH + N_BEARING):  # noqa: F821
        engaged[q] = 1.0 if (side[2 * q] == 1 or side[2 * q + 1] == -1) else 0.0


def side_of(value, rate, tol, previous):
    """Side of a surface; on it (|value| <= tol), the side the trajectory is heading to."""
    if value > tol:
        return 1
    if value < -tol:
        return -1
    if rate > 0.0:
        return 1
    if rate < 0.0:
        return -1
    return previous


def surface_on_extension(e, theta, omega, s0, h, y, f, y1, f1, K, dense, p, cf, surfaces, z_tmp, obs_tmp):
    """(value, slope in theta) of switching function e on the tableau's continuous extension
    (obs_tmp holds that point; the slope is h times its observed rate)."""
    dense_state(theta, h, y, f, y1, f1, K, dense, z_tmp)  # noqa: F821 (step.py)
    phase = omega * (s0 + theta * h)
    observe(z_tmp, math.cos(phase), math.sin(phase), p, cf, obs_tmp)  # noqa: F821
    value, rate = surface(e, obs_tmp, surfaces)
    return value, h * rate


def locate(e, side_from, g_end, tol, omega, s0, h, y, f, y1, f1, K, dense, p, cf, surfaces, obs0, obs1, z_tmp,
           obs_tmp):
    """(theta, slope, evaluations): where function e first leaves `side_from` within the step,
    and its slope in theta there.

    On the step's continuous extension: the tableau's own, or, without one (fixed-step
    methods), the cubic Hermite interpolant of the function's values and rates at the step
    ends (obs0, obs1), as accurate as the step and evaluated here in registers (a call
    passing the state's arrays costs more than the cubic).
    Newton's method inside a bracket that every evaluation narrows; a Newton step that would
    leave the bracket is replaced by an Illinois (weighted regula falsi) step. From the
    regula falsi start Newton takes about three evaluations where Illinois took five.
    theta = -1 when no bracket is found (a graze: the function touches the surface and
    turns back inside one step). The step must end off side_from.
    """
    if abs(g_end) <= tol:
        return 1.0, 0.0, 0
    cubic = dense.shape[0] == 0
    g0, r0 = surface(e, obs0, surfaces)
    g1, r1 = surface(e, obs1, surfaces)
    d0, d1 = h * r0, h * r1
    evaluations = 0
    lo = 0.0
    g_lo = g0               # the cubic's value at 0, exactly
    if not cubic:
        g_lo, _ = surface_on_extension(e, 0.0, omega, s0, h, y, f, y1, f1, K, dense, p, cf, surfaces, z_tmp, obs_tmp)
        evaluations = 1
    if g_lo * side_from <= tol:
        # the step starts on the surface: move in until the function is clearly on side_from
        lo = -1.0
        theta = 0.5
        for _ in range(40):
            if cubic:
                value = hermite(theta, g0, d0, g1, d1)  # noqa: F821 (step.py)
            else:
                value, _ = surface_on_extension(e, theta, omega, s0, h, y, f, y1, f1, K, dense, p, cf, surfaces,
                                                z_tmp, obs_tmp)
            evaluations += 1
            if value * side_from > tol:
                lo = theta
                g_lo = value
                break
            theta *= 0.5
        if lo < 0.0:
            return -1.0, 0.0, evaluations
    hi = 1.0
    g_hi = g_end
    theta = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
    slope = 0.0
    last = 0
    for _ in range(60):
        if cubic:
            value, slope = hermite(theta, g0, d0, g1, d1), hermite_slope(theta, g0, d0, g1, d1)  # noqa: F821
        else:
            value, slope = surface_on_extension(e, theta, omega, s0, h, y, f, y1, f1, K, dense, p, cf, surfaces,
                                                z_tmp, obs_tmp)
        evaluations += 1
        if abs(value) <= tol or hi - lo < 1e-15:
            break
        if (value > 0.0) == (g_hi > 0.0):
            hi, g_hi = theta, value
            if last == 1:
                g_lo *= 0.5
            last = 1
        else:
            lo, g_lo = theta, value
            if last == -1:
                g_hi *= 0.5
            last = -1
        newton = theta - value / slope if slope != 0.0 else lo
        theta = newton if lo < newton < hi else (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
    return theta, slope, evaluations
